# An outside project using occ4d's model libraries from the installed package (components), as a
# user's would: no DDS, no server.
cmake_minimum_required(VERSION 3.22)
project(occ4d_model_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)

find_package(occ4d 0.1 REQUIRED COMPONENTS forecast planner map metrics)
add_executable(occ4d_model_consumer main.cpp)
target_link_libraries(occ4d_model_consumer PRIVATE occ4d::forecast occ4d::planner occ4d::map occ4d::metrics)
