# hsusim_srv: every .c file in server/ except the daemon's main (main.c); schema/ migrations
# are compiled in (see schema/CMakeLists.txt).
file(GLOB srv_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
list(FILTER srv_sources EXCLUDE REGEX "/main\\.c$")
if(srv_sources)
  add_library(hsusim_srv STATIC ${srv_sources})
  target_include_directories(hsusim_srv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(hsusim_srv PUBLIC hsusim_api PkgConfig::MHD PkgConfig::SQLITE PkgConfig::ZLIB PkgConfig::CURL PkgConfig::PQ Threads::Threads)
  # The SQL migrations of schema/, embedded as C strings (schema/CMakeLists.txt).
  add_subdirectory(${CMAKE_SOURCE_DIR}/schema ${CMAKE_BINARY_DIR}/schema)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.c)
    add_executable(hsusimd main.c)
    target_link_libraries(hsusimd PRIVATE hsusim_srv)
  endif()
endif()
