# hsusim_cli: the `hsusim` command line, every .c file in cli/ except its main (cli_main.c), on
# hsusim_api. The server does not link it.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
list(FILTER cli_sources EXCLUDE REGEX "cli_main\\.c$")
add_library(hsusim_cli STATIC ${cli_sources})
target_include_directories(hsusim_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hsusim_cli PUBLIC hsusim_api)
add_executable(hsusim cli_main.c)
target_link_libraries(hsusim PRIVATE hsusim_cli)
