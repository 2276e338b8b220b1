# occ4d-render: renders exported layers (PCD/PLY) without a server; --demo for a built-in scene.
add_executable(occ4d-render main.cpp demo_scene.cpp)
target_link_libraries(occ4d-render PRIVATE occ4d::render occ4d::export CLI11::CLI11)
occ4d_target_options(occ4d-render)
install(TARGETS occ4d-render RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
