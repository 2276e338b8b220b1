# Parts of occ4d-server's DDS adapter that can be tested without DDS.
occ4d_add_test(test_server_daemon
  SOURCES test_cancel_book.cpp test_request_validation.cpp
  LIBS occ4d_server_daemon
  DEFINITIONS OCC4D_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
