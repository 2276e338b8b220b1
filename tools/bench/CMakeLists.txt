# occ4d-bench: one executable, one suite per suite_<name>.cpp (fusion, query, forecast, plan, export).
find_package(benchmark REQUIRED)
file(GLOB OCC4D_BENCH_SUITES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/suite_*.cpp)
list(SORT OCC4D_BENCH_SUITES)
add_executable(occ4d-bench main.cpp bench_server.cpp bench_frames.cpp bench_raw_dds.cpp bench_ddsperf.cpp ${OCC4D_BENCH_SUITES})
# occ4d_transport: the raw DDS ping-pong (bench_raw_dds.cpp) uses occ4d's config, QoS and IDL types;
# Cyclone's ddsperf (bench_ddsperf.cpp) runs with that config.
target_link_libraries(occ4d-bench PRIVATE benchmark::benchmark occ4d::model_core occ4d::transport)
# Each suite's libraries are linked as they exist (generator expressions: tools/sim is
# configured after this folder).
foreach(_lib occ4d_server_core occ4d_client occ4d_box_scene occ4d_forecast occ4d_planner occ4d_metrics occ4d_export occ4d_sim)
  target_link_libraries(occ4d-bench PRIVATE $<$<TARGET_EXISTS:${_lib}>:${_lib}>)
endforeach()
target_compile_definitions(occ4d-bench PRIVATE OCC4D_BIN_DIR="${CMAKE_BINARY_DIR}")
occ4d_target_options(occ4d-bench)
# The benchmarks are for developers: installed only on request.
if(OCC4D_INSTALL_DEVELOPER_TOOLS)
  install(TARGETS occ4d-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
