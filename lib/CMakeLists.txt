# librod: the renderer. No network code (DESIGN.md). One concept per header under rod/.
# zlib: CRC-32 of cache batches and files (rod/cache/record_io.cpp).
find_package(ZLIB REQUIRED)
file(GLOB_RECURSE ROD_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rod/*.cpp)
# Image files live in a library of their own: OpenImageIO as Debian builds it loads 260
# shared libraries (ffmpeg, GDAL, DCMTK, ...), and their symbol lookups took 0.25-0.3 s of
# every process start. rod-worker writes no image and so does not link it (a weak fmt
# symbol that image_io.o happened to define had pulled it, and OpenImageIO, into the worker).
set(ROD_IMAGE_FILE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/rod/image/image_io.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/rod/guidance/guidance_map_files.cpp)
list(REMOVE_ITEM ROD_LIB_SOURCES ${ROD_IMAGE_FILE_SOURCES})
add_library(rod_lib STATIC ${ROD_LIB_SOURCES})
target_include_directories(rod_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(rod_lib PUBLIC ROD_VERSION="${PROJECT_VERSION}")
target_link_libraries(rod_lib
  PUBLIC tl::expected spdlog::spdlog fmt::fmt TBB::tbb
  PRIVATE rod_warnings ZLIB::ZLIB embree ${OpenCV_LIBS}
          nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader_double Threads::Threads)
target_include_directories(rod_lib SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

add_library(rod_image_files STATIC ${ROD_IMAGE_FILE_SOURCES})
target_link_libraries(rod_image_files PUBLIC rod_lib PRIVATE rod_warnings OpenImageIO::OpenImageIO)
