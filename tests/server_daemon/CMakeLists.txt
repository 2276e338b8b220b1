# Parts of occ4d-server that can be tested without DDS: the cancel book, request decoding and the
# endpoint services (plan, export and query; service_fixture.hpp is their shared map and demo frame).
occ4d_add_test(test_server_daemon
  SOURCES test_cancel_book.cpp test_request_validation.cpp test_plan_service.cpp test_export_service.cpp test_query_service.cpp test_work_queue.cpp test_frame_decoding.cpp
  LIBS occ4d_server_daemon occ4d_box_scene ${OCTOMAP_LIBRARIES}
  DEFINITIONS OCC4D_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(test_server_daemon SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
