# tools/: thin programs over the libraries. common/ (shared CLI helpers), scene/ (the built-in
# scene) and sim/ (the simulator library and occ4d-sim) come first: the tools after them link them.
occ4d_add_subdirectories(common scene sim eval forecast_eval import plan_eval render replay soak bench)
