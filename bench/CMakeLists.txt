# Benchmarks: every bench_*.c is an executable in build/bin (run by `make bench`).
# bench_core_hsu_methods measures CVODE against ARKODE's ARKStep (libsundials-dev ships it;
# only this benchmark links it: the core integrates with CVODES alone).
find_library(SUNDIALS_ARKODE sundials_arkode REQUIRED)
foreach(layer core api srv)
  file(GLOB b CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_${layer}_*.c)
  foreach(src ${b})
    get_filename_component(name ${src} NAME_WE)
    if(layer STREQUAL "srv" AND NOT TARGET hsusim_srv)
      continue()
    endif()
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE hsusim_${layer})
    if(name STREQUAL "bench_core_hsu_methods")
      target_link_libraries(${name} PRIVATE ${SUNDIALS_ARKODE})
    endif()
  endforeach()
endforeach()
