# find_package(occ4d) from an outside project against a fresh install prefix (docs: README "From another CMake project").
add_test(NAME package_consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.sh ${PROJECT_BINARY_DIR}
                 ${CMAKE_CURRENT_SOURCE_DIR}/consumer $<TARGET_FILE:occ4d-server> 191
                 ${CMAKE_CURRENT_SOURCE_DIR}/consumer_model)
set_tests_properties(package_consumer PROPERTIES TIMEOUT 900)
