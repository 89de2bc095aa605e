# schema/: numbered SQL migrations (NNN_name.sql), compiled into hsusim_srv as C strings.
# The generated file defines `const struct store_migration store_migrations[]` (version, name,
# sql) in ascending order and `const int store_migration_count`; server/store.c applies every
# migration whose number is above PRAGMA user_version.
file(GLOB schema_sql CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/[0-9][0-9][0-9]_*.sql)
list(SORT schema_sql)
# The list goes to the script with "|" between files: a ";" would split the command-line
# argument in add_custom_command as soon as there are two migrations.
string(REPLACE ";" "|" schema_sql_arg "${schema_sql}")
set(schema_c ${CMAKE_CURRENT_BINARY_DIR}/schema_sql.c)
add_custom_command(OUTPUT ${schema_c}
  COMMAND ${CMAKE_COMMAND} -DOUT=${schema_c} "-DSQL_FILES=${schema_sql_arg}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_sql.cmake
  DEPENDS ${schema_sql} ${CMAKE_CURRENT_SOURCE_DIR}/embed_sql.cmake
  COMMENT "Embedding SQL migrations" VERBATIM)
# An object library here (custom command outputs are only visible in their own directory),
# whose objects go into hsusim_srv.
add_library(hsusim_schema OBJECT ${schema_c})
target_include_directories(hsusim_schema PRIVATE ${CMAKE_SOURCE_DIR}/server)
target_link_libraries(hsusim_schema PRIVATE hsusim_api)
target_sources(hsusim_srv PRIVATE $<TARGET_OBJECTS:hsusim_schema>)
