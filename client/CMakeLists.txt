# client/: occ4d::client (the C++ library that hides DDS) and the `occ4d` command line.
add_library(occ4d_client src/client.cpp src/publisher.cpp src/export_client.cpp)
add_library(occ4d::client ALIAS occ4d_client)
# Its public headers are C++17 (std::optional, std::variant): a consumer gets at least that.
target_compile_features(occ4d_client PUBLIC cxx_std_17)
target_include_directories(occ4d_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# DDS stays inside: the public headers only need Eigen and the model's frame structs.
target_link_libraries(occ4d_client PUBLIC occ4d::model_core PRIVATE occ4d::transport Threads::Threads)
occ4d_target_options(occ4d_client)

add_subdirectory(cli)
