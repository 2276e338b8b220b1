# Action-conditioned forecasters (docs/DESIGN.md "World model"): the kinematic default, the static
# baseline, the learned forecaster (OpenCV dnn), the ego motion an action implies and ego-centric
# future windows. Pure: no DDS, no files (the learned model's ONNX bytes are compiled in).
enable_language(ASM)
find_package(OpenCV REQUIRED COMPONENTS core dnn)
set(OCC4D_LEARNED_MODEL "${PROJECT_SOURCE_DIR}/model/learned/learned.onnx")
configure_file(src/learned_model.S.in "${CMAKE_CURRENT_BINARY_DIR}/learned_model.S" @ONLY)
set_source_files_properties("${CMAKE_CURRENT_BINARY_DIR}/learned_model.S" PROPERTIES OBJECT_DEPENDS
  "${OCC4D_LEARNED_MODEL}")
add_library(occ4d_forecast
  src/forecaster.cpp
  src/ego_motion.cpp
  src/motion.cpp
  src/instances.cpp
  src/kinematic.cpp
  src/kinematic_tracking.cpp
  src/kinematic_movers.cpp
  src/kinematic_raster.cpp
  src/static_forecaster.cpp
  src/ego_windows.cpp
  src/learned.cpp
  src/learned_decode.cpp
  "${CMAKE_CURRENT_BINARY_DIR}/learned_model.S")
add_library(occ4d::forecast ALIAS occ4d_forecast)
target_include_directories(occ4d_forecast PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(occ4d_forecast SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(occ4d_forecast PUBLIC occ4d::model_core PRIVATE ${OpenCV_LIBS})
occ4d_target_options(occ4d_forecast)
