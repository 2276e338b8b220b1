# tools/: thin programs over the libraries. Each sub-folder with a CMakeLists.txt is one tool.
occ4d_add_component_dirs()
