#!/usr/bin/python3
"""it_security.py - hsusimd's security promises (issue 6, "Security" and "Slow clients").

Usage: it_security.py BIN_DIR SOURCE_DIR WORK_DIR

1. Tokens: the route table of server/srv_http.c is read, and every route flagged R_WRITE is
   requested without a token, with a wrong token, with the token's prefix, with the token plus
   a character, and with another scheme: each is 401 with WWW-Authenticate and changes nothing
   (no job, no parameter set, nothing dismissed). With the token each passes authentication.
2. Tokens never logged: with --log-level debug, after requests carrying the valid token and
   wrong ones, neither appears in the server's log output nor in the database file.
3. Path traversal: static files are served from one directory; a secret file beside it, a
   symbolic link out of it and /etc/passwd are never served, whatever the spelling (.., %2e%2e,
   %2E%2e, %2f, %5c, backslash, double encoding %252e, overlong UTF-8 %c0%ae, //, /./, NUL).
   Requests are written on raw sockets so that no client library normalises them.
4. SQL: every sqlite3_exec / sqlite3_prepare* call in server/ and api/ gets its SQL from a
   string literal (macros of literals included), a constant pointer to literals, a static
   table of literals, the embedded schema migrations, or a buffer formatted from a literal
   whose %s arguments are literals (integers may be formatted: they cannot carry SQL).
   Anything else fails the test.
5. Slowloris: with --connection-timeout 2, a client dribbling its headers slower than the
   timeout is closed by the server; 40 clients dribbling one byte every 0.3 s hold no worker
   and no HTTP thread: /healthz and a synchronous job are served promptly meanwhile.
"""
import glob
import os
import re
import socket
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (the server helpers: Server, check, failures;
#                                   every server it starts is killed at exit)

SRC = sys.argv[2]
WORK = srvlib.WORK
check = srvlib.check
TOKEN = "s3cr3t-Token-for-it_security-7f1c9a"
OTHER = "another-valid-token-2b8e"


def raw(port, data, timeout=10):
    """Sends bytes on a fresh connection; returns (status, body bytes)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(data)
    s.shutdown(socket.SHUT_WR)
    buf = b""
    try:
        while True:
            b = s.recv(65536)
            if not b:
                break
            buf += b
    except socket.timeout:
        pass
    s.close()
    m = re.match(rb"HTTP/1\.[01] (\d{3})", buf)
    return (int(m.group(1)) if m else 0), buf.partition(b"\r\n\r\n")[2]


def request(port, method, target, headers=(), body=b""):
    head = "%s %s HTTP/1.1\r\nHost: t\r\nConnection: close\r\n" % (method, target)
    for h in headers:
        head += h + "\r\n"
    if body:
        head += "Content-Type: application/json\r\nContent-Length: %d\r\n" % len(body)
    return raw(port, head.encode("latin-1") + b"\r\n" + body)


def write_routes():
    with open(os.path.join(SRC, "server", "srv_http.c")) as f:
        text = f.read()
    table = text[text.index("routes[] = {"):]
    table = table[:table.index("};")]
    out = []
    for m in re.finditer(r'\{"(\w+)",\s*"([^"]+)",\s*\w+,\s*"\w+",\s*([^}]+)\}', table):
        if "R_WRITE" in m.group(3):
            out.append((m.group(1), m.group(2), "R_BODY" in m.group(3)))
    return out


def tokens():
    tokfile = os.path.join(WORK, "tokens.txt")
    with open(tokfile, "w") as f:
        f.write("# test tokens\n%s\n%s\n" % (TOKEN, OTHER))
    s = srvlib.Server("security-tokens", "--workers", "1", "--token-file", tokfile,
                      "--log-level", "debug")
    # a job and a parameter set to aim the writes at
    auth = {"Authorization": "Bearer " + TOKEN}
    st, d = s.js("POST", "/processes/ride-modes/execution", {"inputs": {}},
                 dict(auth, Prefer="respond-async"))
    job = d["jobID"]
    s.wait(job)
    st, ps = s.js("POST", "/parameter-sets", {"kind": "hsu_unit", "name": "u",
                                              "values": {"preset": "paper-test-unit"}}, auth)
    routes = write_routes()
    check(len(routes) >= 4, "route table read: %d write routes %s" %
          (len(routes), [m + " " + p for m, p, _ in routes]))
    bad_headers = [[], ["Authorization: Bearer wrong"], ["Authorization: Bearer " + TOKEN[:-1]],
                   ["Authorization: Bearer " + TOKEN + "x"], ["Authorization: Basic " + TOKEN],
                   ["Authorization: " + TOKEN], ["Authorization: Bearer"],
                   ["Authorization: Bearer " + TOKEN.upper()]]
    n401 = total = 0
    for method, pattern, has_body in routes:
        param = job if pattern.startswith("/jobs") else ps["id"] if "parameter-sets" in pattern \
            else "hsu-sine"
        target = pattern.replace("{}", param)
        body = b'{"inputs": {}}' if "execution" in pattern else \
            b'{"kind": "hsu_unit", "name": "x", "values": {}}' if has_body else b""
        for hdrs in bad_headers:
            st, data = request(s.port, method, target, hdrs, body)
            total += 1
            if st == 401:
                n401 += 1
            else:
                print("     %s %s with %s -> %d" % (method, target, hdrs, st))
        st, _ = request(s.port, method, target, ["Authorization: Bearer " + OTHER], body)
        check(st != 401, "%s %s with a valid token passes authentication (%d)" % (method, pattern, st))
    check(n401 == total, "every write route without a valid token -> 401 (%d of %d)" % (n401, total))
    st, data = request(s.port, "POST", "/processes/hsu-sine/execution", [], b'{"inputs": {}}')
    st2, h = None, None
    sock = socket.create_connection(("127.0.0.1", s.port), timeout=10)
    sock.sendall(b"DELETE /jobs/x HTTP/1.1\r\nHost: t\r\nConnection: close\r\n\r\n")
    head = sock.recv(65536).decode("latin-1")
    sock.close()
    check(head.startswith("HTTP/1.1 401") and "WWW-Authenticate: Bearer" in head,
          "401 carries WWW-Authenticate: Bearer")
    st, doc = s.js("GET", "/jobs?limit=1000")
    check(len(doc["jobs"]) == 1, "no job was created by a refused write (%d job: the setup's; "
          "the valid-token POST was a 400)" % len(doc["jobs"]))
    st, doc = s.js("GET", "/parameter-sets/" + ps["id"])
    check(st == 404, "the parameter set was deleted only by the valid-token DELETE")
    check(s.stop() == 0, "exit 0")
    with open(os.path.join(s.dir, "stderr.log"), "rb") as f:
        log = f.read()
    lines = log.count(b"\n")
    check(lines > 50, "the debug log has %d lines to search" % lines)
    leaked = [t for t in (TOKEN, OTHER, "wrong", TOKEN[:-1]) if t.encode() in log]
    check(not leaked, "no token (valid or tried) appears in the log output %s" % leaked)
    dbbytes = b""
    for f in glob.glob(s.db + "*"):
        with open(f, "rb") as fh:
            dbbytes += fh.read()
    check(TOKEN.encode() not in dbbytes and OTHER.encode() not in dbbytes,
          "no token is stored in the database")


def traversal():
    static = os.path.join(WORK, "sec-static")
    srvlib.write_file(os.path.join(static, "index.html"), "<!doctype html><title>dashboard</title>\n")
    srvlib.write_file(os.path.join(static, "js", "app.js"), "export const ok = 1;\n")
    secret = srvlib.write_file(os.path.join(WORK, "secret.txt"), "TOP-SECRET-outside-the-root\n")
    link = os.path.join(static, "link.txt")
    if not os.path.lexists(link):
        os.symlink(secret, link)
    s = srvlib.Server("security-static", "--workers", "1", "--static-dir", static)
    st, body = request(s.port, "GET", "/js/app.js")
    check(st == 200 and b"ok = 1" in body, "a file inside the root is served")
    paths = ["/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt", "/%2E%2e/secret.txt",
             "/.%2e/secret.txt", "/%2e%2e%2fsecret.txt", "/..%2fsecret.txt", "/js%2f..%2f..%2fsecret.txt",
             "/%252e%252e/secret.txt", "/%252e%252e%252fsecret.txt", "/..%5csecret.txt",
             "/..\\secret.txt", "/js\\..\\..\\secret.txt", "/%c0%ae%c0%ae/secret.txt",
             "/link.txt", "/js/../link.txt", "//etc/passwd", "/../../../../../../etc/passwd",
             "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/javascript/../../../etc/passwd",
             "/javascript/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/./secret.txt", "/js/./../../secret.txt",
             "/%00/../secret.txt", "/index.html%00.js", "/..;/secret.txt", "/...//secret.txt"]
    bad = []
    for p in paths:
        st, body = request(s.port, "GET", p)
        inside = b"<title>dashboard" in body or b'"title":"hsusim"' in body
        if b"TOP-SECRET" in body or b"root:" in body:
            bad.append((p, st))
        elif st not in (400, 403, 404) and not (st == 200 and inside):
            bad.append((p, st))  # a NUL cuts the decoded path: "/%00/.." is "/", inside
    check(not bad, "%d escape spellings: nothing outside the root served (400/403/404, or the index when a "
          "NUL cuts the path) %s" % (len(paths), bad))
    st, _ = request(s.port, "GET", "/healthz")
    check(st == 200, "alive after the escapes")
    check(s.stop() == 0, "exit 0")


# ---- SQL built from strings

def strip_comments(text):
    text = re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)
    return text.replace("\\\n", " ")  # join continued lines (macros)


def split_args(s):
    """Top-level comma split of a C argument list (s starts after '(')."""
    args, depth, cur, i, instr = [], 0, "", 0, False
    while i < len(s):
        c = s[i]
        if instr:
            cur += c
            if c == "\\":
                cur += s[i + 1]
                i += 1
            elif c == '"':
                instr = False
        elif c == '"':
            instr = True
            cur += c
        elif c in "([{":
            depth += 1
            cur += c
        elif c in ")]}":
            if depth == 0:
                args.append(cur.strip())
                return args
            depth -= 1
            cur += c
        elif c == "," and depth == 0:
            args.append(cur.strip())
            cur = ""
        else:
            cur += c
        i += 1
    return args


def is_literal(expr, macros):
    e = re.sub(r'"(\\.|[^"\\])*"', "", expr)  # drop string literals
    for m in macros:
        e = re.sub(r"\b%s\b" % m, "", e)
    return e.strip() == "" and ('"' in expr or any(re.search(r"\b%s\b" % m, expr) for m in macros))


def literal_ternary(expr, macros):
    m = re.match(r"^(.*?)\?(.*):(.*)$", expr, re.S)
    return is_literal(expr, macros) or bool(m and is_literal(m.group(2), macros) and
                                            is_literal(m.group(3), macros))


def initializer(text, i):
    """The expression from text[i] to the first ';' outside string literals."""
    out, instr = "", False
    while i < len(text):
        c = text[i]
        if instr and c == "\\":
            out += text[i:i + 2]
            i += 2
            continue
        if c == '"':
            instr = not instr
        elif c == ";" and not instr:
            break
        out += c
        i += 1
    return out.strip()


def expand_calls(body, fdefs):
    """body with every call of a function-like macro of fdefs ({name: (params, text)})
    replaced by its text, the parameters substituted by the call's arguments."""
    out, i = "", 0
    for m in re.finditer(r"\b(\w+)\s*\(", body):
        if m.start() < i or m.group(1) not in fdefs:
            continue
        params, text = fdefs[m.group(1)]
        args = split_args(body[m.end():])
        end, depth, j = m.end(), 1, m.end()
        while j < len(body) and depth:  # the call's closing parenthesis (no strings in args
            depth += {"(": 1, ")": -1}.get(body[j], 0)  # of these macros but names)
            j += 1
        for name, arg in zip(params, args):
            text = re.sub(r"\b%s\b" % re.escape(name), lambda _: arg, text)
        out += body[i:m.start()] + text
        i = j
    return out + body[i:]


def header_defs():
    """Object-like macros of the project's headers (a file's SQL may use a literal macro of a
    header it includes, such as api.h's API_PROBLEM_URN)."""
    defs = {}
    for path in sorted(glob.glob(os.path.join(SRC, "*", "*.h"))):
        with open(path) as f:
            text = strip_comments(f.read())
        defs.update({m.group(1): m.group(2) for m in re.finditer(
            r'^#define[ \t]+(\w+)[ \t]+(\S[^\n]*)$', text, re.M)})
    return defs


def sql_grep():
    problems, calls = [], 0
    hdefs = header_defs()
    for path in sorted(glob.glob(os.path.join(SRC, "server", "*.c")) +
                       glob.glob(os.path.join(SRC, "api", "*.c"))):
        with open(path) as f:
            text = strip_comments(f.read())
        # object-like macros made of string literals, and (to a fixed point) of literals and
        # such macros
        defs = dict(hdefs)
        defs.update({m.group(1): m.group(2) for m in re.finditer(
            r'^#define[ \t]+(\w+)[ \t]+(\S[^\n]*)$', text, re.M)})
        macros = []
        while True:
            more = [n for n, body in defs.items() if n not in macros and is_literal(body, macros)]
            if not more:
                break
            macros += more
        # function-like macros (a table's rows written once for several variants): expanded
        # in table bodies with their arguments, so that each expanded row is checked as if
        # written out; a non-literal argument makes its rows non-literal
        fdefs = {m.group(1): ([a.strip() for a in m.group(2).split(",")], m.group(3)) for m in
                 re.finditer(r'^#define[ \t]+(\w+)\(([^)]*)\)[ \t]*(\S[^\n]*)$', text, re.M)}
        tables = {}
        for m in re.finditer(r"static\s+const\s+char\s*\*\s*const\s+(\w+)\s*\[[^\]]*\]\s*=\s*\{(.*?)\};",
                             text, re.S):
            body = expand_calls(m.group(2), fdefs)
            body = re.sub(r'\[[^\]"]*\]\s*=', "", body)
            tables[m.group(1)] = all(is_literal(x, macros) for x in split_args(body + ")") if x)
        for m in re.finditer(r"\b(sqlite3_exec|sqlite3_prepare\w*|sqlite3_mprintf|sqlite3_vmprintf)\s*\(",
                             text):
            calls += 1
            fn = m.group(1)
            args = split_args(text[m.end():])
            where = "%s:%d %s" % (os.path.relpath(path, SRC), text[:m.start()].count("\n") + 1, fn)
            if fn in ("sqlite3_mprintf", "sqlite3_vmprintf"):
                problems.append(where + ": SQL formatted with sqlite3_mprintf")
                continue
            sql = args[1] if len(args) > 1 else ""
            if is_literal(sql, macros) or literal_ternary(sql, macros):
                continue
            t = re.match(r"^(\w+)\s*\[", sql)
            if t and tables.get(t.group(1)):
                continue
            if re.match(r"^\w+->sql$", sql) and "store_migrations" in text:
                continue  # schema/ migrations, embedded at build time
            v = re.match(r"^(\w+)$", sql)
            if v and any(literal_ternary(initializer(text, d.end()), macros) for d in re.finditer(
                    r"const\s+char\s*\*\s*(?:const\s+)?%s\s*=" % v.group(1), text)):
                continue  # a constant pointer to literals
            if v:
                name = v.group(1)
                # a local buffer: how was it filled?
                fills = [x for x in re.finditer(r"\b(snprintf|sprintf|strcat|strncat|strcpy|memcpy)\s*\(\s*%s\b"
                                                % name, text)]
                ok = bool(fills)
                for x in fills:
                    if x.group(1) not in ("snprintf", "sprintf"):
                        ok = False
                        break
                    fa = split_args(text[x.end() - len(name):])
                    fmt_i = 2 if x.group(1) == "snprintf" else 1
                    if len(fa) <= fmt_i or not is_literal(fa[fmt_i], macros):
                        ok = False
                        break
                    fmt = re.sub(r'"\s*"', "", fa[fmt_i])
                    convs = re.findall(r"%[-+ #0-9.]*(?:hh|h|ll|l|z|j|t)?([a-zA-Z%])", fmt)
                    convs = [c for c in convs if c != "%"]
                    for c, a in zip(convs, fa[fmt_i + 1:]):
                        if c == "s" and not literal_ternary(a, macros):
                            ok = False
                        elif c not in "sdiuxXc":
                            ok = False
                if ok:
                    continue
            problems.append("%s: SQL from a non-literal expression `%s`" % (where, sql[:80]))
    check(calls >= 5, "SQL calls found in server/ and api/: %d" % calls)
    for p in problems:
        print("     " + p)
    check(not problems, "every SQL statement comes from literals (values bound, never spliced)")


def slowloris():
    s = srvlib.Server("security-slow", "--workers", "1", "--threads", "2",
                      "--connection-timeout", "2")
    # 1. slower than the timeout: closed by the server
    c = socket.create_connection(("127.0.0.1", s.port), timeout=10)
    t0 = time.time()
    closed_at = None
    req = b"GET /healthz HTTP/1.1\r\nHost: slow\r\n\r\n"
    for ch in req:
        try:
            c.sendall(bytes([ch]))
        except OSError:
            closed_at = time.time() - t0
            break
        c.settimeout(3.0)
        try:
            if c.recv(1) == b"":
                closed_at = time.time() - t0
                break
        except socket.timeout:
            pass
        except OSError:
            closed_at = time.time() - t0
            break
    c.close()
    check(closed_at is not None and closed_at < 6,
          "headers dribbled slower than --connection-timeout 2: closed by the server after %s s"
          % (None if closed_at is None else round(closed_at, 1)))
    # 2. 40 fast dribblers hold neither HTTP threads nor workers
    stop = threading.Event()
    socks = []

    def dribble():
        try:
            k = socket.create_connection(("127.0.0.1", s.port), timeout=10)
        except OSError:
            return
        socks.append(k)
        msg = b"GET /jobs HTTP/1.1\r\nHost: slow\r\nX-Padding: " + b"a" * 1000
        i = 0
        while not stop.is_set():
            try:
                k.sendall(msg[i % len(msg):i % len(msg) + 1])
            except OSError:
                return
            i += 1
            time.sleep(0.3)

    threads = [threading.Thread(target=dribble, daemon=True) for _ in range(40)]
    for t in threads:
        t.start()
    time.sleep(1.5)
    worst = 0
    for _ in range(10):
        t0 = time.time()
        st, _ = request(s.port, "GET", "/healthz")
        worst = max(worst, time.time() - t0)
        if st != 200:
            worst = 99
    check(worst < 1.0, "with 40 slowloris clients, /healthz answers in %.3f s at worst" % worst)
    t0 = time.time()
    st, doc = s.js("POST", "/processes/ride-modes/execution", {"inputs": {}})
    check(st == 200 and "modes" in (doc or {}),
          "a synchronous job runs meanwhile (%.2f s)" % (time.time() - t0))
    stop.set()
    for k in socks:
        k.close()
    check(s.stop() == 0, "exit 0")


if __name__ == "__main__":
    srvlib.run_tests(sql_grep, tokens, traversal, slowloris)
