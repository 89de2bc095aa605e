# Tests, registered by file name so that nobody edits this file to add one:
#   test_core_*.c  a plain main (tests/check.h) linked against hsusim_core
#   test_api_*.c   linked against hsusim_api (and so core) and the CLI's hsusim_cli
#   test_srv_*.c   linked against hsusim_srv
#   it_*.sh        end-to-end scripts: run as `bash it_X.sh BIN_DIR SOURCE_DIR WORK_DIR`
#   it_*.py        end-to-end scripts: run as `/usr/bin/python3 it_X.py BIN_DIR SOURCE_DIR WORK_DIR`
# A file named *_slow.* gets the label "slow" (skipped in the sanitizer pass of `make test`).
# hsusim_layer_programs(PREFIX VAR): an executable for every PREFIX_<layer>_*.c of the calling
# folder (layer core, api or srv; srv only where the server is built), linked against that
# layer's library hsusim_<layer>; their names in VAR. bench/ (added after tests/) uses it too.
function(hsusim_layer_programs prefix var)
  set(made)
  foreach(layer core api srv)
    file(GLOB t CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${prefix}_${layer}_*.c)
    foreach(src ${t})
      get_filename_component(name ${src} NAME_WE)
      if(layer STREQUAL "srv" AND NOT TARGET hsusim_srv)
        continue()
      endif()
      add_executable(${name} ${src})
      target_link_libraries(${name} PRIVATE hsusim_${layer})
      list(APPEND made ${name})
    endforeach()
  endforeach()
  set(${var} ${made} PARENT_SCOPE)
endfunction()

hsusim_layer_programs(test tests)
foreach(name ${tests})
  if(name MATCHES "^test_api_")
    target_link_libraries(${name} PRIVATE hsusim_cli) # test_api_rig drives `rig-import`
  endif()
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  if(name MATCHES "_slow$")
    set_tests_properties(${name} PROPERTIES LABELS slow)
  endif()
endforeach()
file(GLOB scripts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/it_*.sh ${CMAKE_CURRENT_SOURCE_DIR}/it_*.py)
foreach(src ${scripts})
  get_filename_component(name ${src} NAME_WE)
  get_filename_component(ext ${src} EXT)
  if(ext STREQUAL ".sh")
    set(interp bash)
  else()
    set(interp /usr/bin/python3)
  endif()
  add_test(NAME ${name} COMMAND ${interp} ${src} ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR}
    ${CMAKE_BINARY_DIR}/tests/work_${name})
  # exit status 77: the script could not run here (e.g. no network namespaces) and says why
  set_tests_properties(${name} PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)
  if(name STREQUAL "it_container_slow")
    # On a machine without the podman cache the test first debootstraps the base image
    # (300 s) and builds the image from no cache (564 s under load, measured): 900 s ran out.
    set_tests_properties(${name} PROPERTIES TIMEOUT 2400)
  endif()
  if(name MATCHES "_slow$")
    set_tests_properties(${name} PROPERTIES LABELS slow)
  endif()
endforeach()
