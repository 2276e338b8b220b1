# occ4d-soak: many client processes against one occ4d-server, with faults (tools/soak/soak_main.cpp).
find_package(CLI11 REQUIRED)
add_executable(occ4d-soak soak_main.cpp)
target_link_libraries(occ4d-soak PRIVATE occ4d::client occ4d_box_scene CLI11::CLI11)
occ4d_target_options(occ4d-soak)
install(TARGETS occ4d-soak RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
