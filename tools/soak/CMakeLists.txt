# occ4d-soak: many client processes against one occ4d-server, with faults (tools/soak/soak_main.cpp).
add_executable(occ4d-soak soak_main.cpp)
target_link_libraries(occ4d-soak PRIVATE occ4d::client occ4d_box_scene CLI11::CLI11)
occ4d_target_options(occ4d-soak)
# A developer's and operator's load tool (docs/ROBUSTNESS.md), installed only on request.
if(OCC4D_INSTALL_DEVELOPER_TOOLS)
  install(TARGETS occ4d-soak RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
