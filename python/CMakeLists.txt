# python/: the `occ4d` Python module (pybind11) over occ4d::client. Built when pybind11 is found
# (OCC4D_BUILD_PYTHON); `cmake --install` puts it into <prefix>/lib/python3.X/dist-packages
# (component occ4d_python). Tests: tests/python (pytest against a real occ4d-server).
# The interpreter is chosen in the top-level CMakeLists.txt (PYTHON_EXECUTABLE).
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(occ4d_python MODULE src/occ4d_module.cpp)
set_target_properties(occ4d_python PROPERTIES OUTPUT_NAME occ4d LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(occ4d_python PRIVATE occ4d::client)
target_compile_definitions(occ4d_python PRIVATE OCC4D_VERSION="${PROJECT_VERSION}")
occ4d_target_options(occ4d_python)

# Relative to the install prefix, where Debian's python3 looks for /usr/local (and /opt/... with
# PYTHONPATH): lib/python3.X/dist-packages. Set OCC4D_PYTHON_INSTALL_DIR to install elsewhere.
execute_process(COMMAND ${PYTHON_EXECUTABLE} -c "import sys; print('lib/python%d.%d/dist-packages' % sys.version_info[:2])"
                OUTPUT_VARIABLE OCC4D_PYTHON_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
set(OCC4D_PYTHON_INSTALL_DIR ${OCC4D_PYTHON_SITE} CACHE PATH "where cmake --install puts the occ4d module (relative = under the prefix)")
install(TARGETS occ4d_python LIBRARY DESTINATION ${OCC4D_PYTHON_INSTALL_DIR} COMPONENT occ4d_python)
set(OCC4D_PYTHON_MODULE_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)
# The type stubs go beside the module, in the build tree (PYTHONPATH=build/python) and installed.
configure_file(occ4d.pyi ${CMAKE_CURRENT_BINARY_DIR}/occ4d.pyi COPYONLY)
install(FILES occ4d.pyi DESTINATION ${OCC4D_PYTHON_INSTALL_DIR} COMPONENT occ4d_python)
