cmake_minimum_required(VERSION 3.25)
project(hsusim VERSION 0.1.0 LANGUAGES C)

# Layers, enforced by link targets (docs: STYLE.md):
#   core/   hsusim_core   numerics only: libm, SUNDIALS, LAPACK(E), cminpack; no I/O, JSON, SQL, HTTP
#   api/    hsusim_api    job documents <-> core (jansson), field tables, presets
#   cli/    hsusim_cli    the `hsusim` command line (on api; the server does not link it)
#   server/ hsusim_srv    HTTP (libmicrohttpd), SQLite store, queue, workers (on api)
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(HSUSIM_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HSUSIM_TSAN "Build everything with ThreadSanitizer" OFF)
# libFuzzer harnesses (tests/fuzz/, clang only): the libraries get fuzzer coverage
# instrumentation with ASan+UBSan, the harnesses link libFuzzer's main.
option(HSUSIM_FUZZ "Build the libFuzzer harnesses of tests/fuzz (needs clang)" OFF)

add_compile_options(-Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wno-unused-parameter)
add_compile_definitions(_POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)
# Sanitizer builds compile at -O1, as the AddressSanitizer and ThreadSanitizer manuals advise
# for usable speed (their Debug build type alone is -O0); with -fno-omit-frame-pointer the
# reports keep whole stacks.
if(HSUSIM_SANITIZE OR HSUSIM_TSAN)
  add_compile_options(-O1)
endif()
if(HSUSIM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(HSUSIM_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(HSUSIM_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HSUSIM_FUZZ needs clang: cmake -DCMAKE_C_COMPILER=clang")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(ZLIB REQUIRED IMPORTED_TARGET zlib)
pkg_check_modules(CURL REQUIRED IMPORTED_TARGET libcurl)
# libpq (Debian libpq-dev): the PostgreSQL job store (server/store_pg.c, --db postgresql://...)
pkg_check_modules(PQ REQUIRED IMPORTED_TARGET libpq)
pkg_check_modules(LAPACKE REQUIRED IMPORTED_TARGET lapacke)
pkg_check_modules(CMINPACK REQUIRED IMPORTED_TARGET cminpack)
# CVODES (CVODE with forward sensitivities, the same CVode* API) for every integrator of the
# core: linking libsundials_cvode beside it would give two definitions of every CVode* symbol.
# Files that need no sensitivities keep including <cvode/cvode.h>: CVODES implements that API
# unchanged (same functions, same constants).
# (Debian's SUNDIALSConfig.cmake names the target SUNDIALS::cvodes_shared; find_library keeps
# the build independent of that spelling.)
find_library(SUNDIALS_CVODES sundials_cvodes REQUIRED)
find_library(SUNDIALS_NVEC sundials_nvecserial REQUIRED)
find_library(SUNDIALS_LSDENSE sundials_sunlinsoldense REQUIRED)
find_library(SUNDIALS_MATDENSE sundials_sunmatrixdense REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(core)
add_subdirectory(api)
add_subdirectory(cli)
add_subdirectory(server)
enable_testing()
add_subdirectory(tests)
add_subdirectory(bench)
if(HSUSIM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
