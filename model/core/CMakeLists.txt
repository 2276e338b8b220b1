add_library(occ4d_model_core
  src/grid.cpp
  src/classes.cpp
  src/validation.cpp
  src/fusion.cpp
  src/action.cpp)
add_library(occ4d::model_core ALIAS occ4d_model_core)
target_compile_features(occ4d_model_core PUBLIC cxx_std_17)  # its headers are C++17
target_include_directories(occ4d_model_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(occ4d_model_core PUBLIC Eigen3::Eigen)
occ4d_target_options(occ4d_model_core)
