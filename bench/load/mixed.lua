-- mixed.lua - wrk script: the mixed load of bench/load/load.sh on a running hsusimd.
--   ~90 % GET /jobs/{id} of the seeded jobs (ids from the file named by env HSUSIM_IDS),
--    ~5 % GET /jobs?limit=10, ~4 % async submissions of a small hsu-sine job,
--    ~1 % DELETE /jobs/{id} of a job this thread submitted (dismissal).
-- done() prints one line "STATUS code count ..." with the replies by status over all threads.
local ids = {}
local threads = {}
local body = '{"inputs": {"excitation": {"type": "sine", "amplitude": 0.04, "frequency": 2, ' ..
             '"cycles": 1, "settle_cycles": 0}, "samples_per_cycle": 50}}'

function setup(thread)
  table.insert(threads, thread)
end

function init(args)
  local f = io.open(os.getenv("HSUSIM_IDS"), "r")
  for line in f:lines() do table.insert(ids, line) end
  f:close()
  counts = {}
  mine = {}
  n = 0
  math.randomseed(os.time() + #threads)
end

function request()
  n = n + 1
  local r = math.random(100)
  if r <= 4 then
    return wrk.format("POST", "/processes/hsu-sine/execution",
                      {["Content-Type"] = "application/json", ["Prefer"] = "respond-async"}, body)
  elseif r <= 5 and #mine > 0 then
    local id = table.remove(mine)
    return wrk.format("DELETE", "/jobs/" .. id)
  elseif r <= 10 then
    return wrk.format("GET", "/jobs?limit=10")
  end
  return wrk.format("GET", "/jobs/" .. ids[math.random(#ids)])
end

function response(status, headers, body)
  counts[status] = (counts[status] or 0) + 1
  local loc = headers["Location"]
  if status == 201 and loc and #mine < 1000 then
    table.insert(mine, string.sub(loc, 7))
  end
end

function done(summary, latency, requests)
  local total = {}
  for _, t in ipairs(threads) do
    local c = t:get("counts")
    for k, v in pairs(c) do total[k] = (total[k] or 0) + v end
  end
  local line = "STATUS"
  for k, v in pairs(total) do line = line .. " " .. k .. "=" .. v end
  print(line)
  io.write(string.format("LATENCY p50_ms=%.3f p90_ms=%.3f p99_ms=%.3f max_ms=%.3f\n",
    latency:percentile(50) / 1000, latency:percentile(90) / 1000,
    latency:percentile(99) / 1000, latency.max / 1000))
  io.write(string.format("ERRORS connect=%d read=%d write=%d timeout=%d status=%d\n",
    summary.errors.connect, summary.errors.read, summary.errors.write,
    summary.errors.timeout, summary.errors.status))
end
