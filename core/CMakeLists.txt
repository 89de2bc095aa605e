# hsusim_core: every .c file in core/ (numerics only; see the top-level CMakeLists.txt)
file(GLOB core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(hsusim_core STATIC ${core_sources})
target_include_directories(hsusim_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hsusim_core PUBLIC ${SUNDIALS_CVODES} ${SUNDIALS_NVEC} ${SUNDIALS_LSDENSE}
  ${SUNDIALS_MATDENSE} PkgConfig::LAPACKE PkgConfig::CMINPACK Threads::Threads m)
