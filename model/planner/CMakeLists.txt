# occ4d::planner -- ST-P3 sampler, Drive-OccWorld's occupancy-based cost on BEV layers and the
# learned scorer (OpenCV dnn). Pure: no DDS, no files (the scorer's ONNX bytes are compiled in).
enable_language(ASM)
find_package(OpenCV REQUIRED COMPONENTS core dnn)
set(OCC4D_LEARNED_PLANNER_MODEL "${PROJECT_SOURCE_DIR}/model/learned_planner/planner.onnx")
configure_file(src/learned_planner_model.S.in "${CMAKE_CURRENT_BINARY_DIR}/learned_planner_model.S" @ONLY)
set_source_files_properties("${CMAKE_CURRENT_BINARY_DIR}/learned_planner_model.S" PROPERTIES OBJECT_DEPENDS
  "${OCC4D_LEARNED_PLANNER_MODEL}")
add_library(occ4d_planner
  src/bev.cpp
  src/params.cpp
  src/fresnel.cpp
  src/sampler.cpp
  src/cost.cpp
  src/learned_scorer.cpp
  src/planner.cpp
  src/synthetic.cpp
  "${CMAKE_CURRENT_BINARY_DIR}/learned_planner_model.S")
add_library(occ4d::planner ALIAS occ4d_planner)
target_include_directories(occ4d_planner PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(occ4d_planner SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(occ4d_planner PUBLIC occ4d::model_core PRIVATE ${OpenCV_LIBS})
occ4d_target_options(occ4d_planner)
