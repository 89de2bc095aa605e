# tests/fuzz: libFuzzer harnesses (configure with -DHSUSIM_FUZZ=ON -DCMAKE_C_COMPILER=clang).
# Every fuzz_*.c is one executable in BUILD/fuzz, linked with libFuzzer's main, ASan and UBSan;
# the libraries it links are instrumented by the top-level HSUSIM_FUZZ flags. Seed corpora
# are under corpus/<harness>/ (made by make_corpus.py); `make fuzz` runs each harness for a
# bounded time (tests/fuzz/run_fuzz.sh).
file(GLOB fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.c)
foreach(src ${fuzz_sources})
  get_filename_component(name ${src} NAME_WE)
  if(name STREQUAL "fuzz_http")
    if(NOT TARGET hsusim_srv)
      continue()
    endif()
    set(lib hsusim_srv)
  else()
    set(lib hsusim_api)
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ${lib})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
