# occ4d_tool_common: header-only helpers the command-line tools share (file in, model library out).
add_library(occ4d_tool_common INTERFACE)
target_include_directories(occ4d_tool_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occ4d_tool_common INTERFACE occ4d::forecast)
