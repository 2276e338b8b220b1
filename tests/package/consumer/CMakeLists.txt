# An outside project using the installed occ4d package, exactly as a user's would:
# the three lines below are what the README tells consumers to write.
cmake_minimum_required(VERSION 3.22)
project(occ4d_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)

find_package(occ4d 0.1 REQUIRED)
add_executable(occ4d_consumer main.cpp)
target_link_libraries(occ4d_consumer PRIVATE occ4d::client)
