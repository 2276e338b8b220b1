# Unit tests of the client library's plain parts (no server): the cost weights by name, Options
# checks.
occ4d_add_test(test_client_types
  SOURCES test_cost_weights.cpp test_options.cpp
  LIBS occ4d::client occ4d::planner)
