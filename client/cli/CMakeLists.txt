add_executable(occ4d main.cpp query_commands.cpp extra_commands.cpp export_commands.cpp)
target_link_libraries(occ4d PRIVATE occ4d::client CLI11::CLI11 nlohmann_json::nlohmann_json)
occ4d_target_options(occ4d)
install(TARGETS occ4d RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
