file(GLOB ROD_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(rod ${ROD_CLI_SOURCES})
target_link_libraries(rod PRIVATE rod_lib rod_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
