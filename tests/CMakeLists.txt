include(GoogleTest)
# One executable per test file, so that a module's tests build and run on their own.
add_library(rod_test_support STATIC test_paths.cpp)
target_include_directories(rod_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Where tests find the project's scenes, the shared scenes (../shared beside the
# checkout) and the rod binary for CLI tests.
target_compile_definitions(rod_test_support PRIVATE
  ROD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ROD_CLI_PATH="$<TARGET_FILE:rod>"
  ROD_SERVER_PATH="$<TARGET_FILE:rod-server>"
  ROD_WORKER_PATH="$<TARGET_FILE:rod-worker>")
target_link_libraries(rod_test_support PRIVATE rod_warnings GTest::gtest)

file(GLOB ROD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lib/*_test.cpp)
foreach(src ${ROD_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE rod_lib rod_image_files rod_test_support rod_warnings
                        GTest::gtest_main GTest::gmock OpenImageIO::OpenImageIO
                        nlohmann_json::nlohmann_json embree)
  add_dependencies(${name} rod)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# The farm: the store's unit tests, in-process gRPC service tests and system tests with
# real processes on loopback.
file(GLOB ROD_SERVER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*_test.cpp)
foreach(src ${ROD_SERVER_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE rod_server_core rod_worker_core rod_test_support rod_warnings
                        GTest::gtest_main GTest::gmock nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE ROD_SERVER_PATH="$<TARGET_FILE:rod-server>"
                            ROD_WORKER_PATH="$<TARGET_FILE:rod-worker>")
  add_dependencies(${name} rod rod-server rod-worker)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
