# librod: the renderer. No network code (DESIGN.md). One concept per header under rod/.
# zlib: CRC-32 of cache batches and files (rod/cache/record_io.cpp).
find_package(ZLIB REQUIRED)
# libxml2: Radiance's BSDF data files (LBNL WINDOW XML, rod/scene/klems_bsdf.cpp).
find_package(LibXml2 REQUIRED)
file(GLOB_RECURSE ROD_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rod/*.cpp)
# Image files live in a library of their own (rod-worker writes none), and OpenImageIO in
# a module loaded only for the files that need it (reading anything but EXR, writing
# JPEG): Debian's libOpenImageIO loads 260 shared libraries (ffmpeg, GDAL, DCMTK, ...),
# whose symbol lookups took 0.25-0.3 s of every process start. EXR goes through OpenEXR,
# PNG through libpng.
set(ROD_IMAGE_FILE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/rod/image/image_io.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/rod/guidance/guidance_map_files.cpp)
set(ROD_OIIO_MODULE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/rod/image/oiio_module.cpp)
list(REMOVE_ITEM ROD_LIB_SOURCES ${ROD_IMAGE_FILE_SOURCES} ${ROD_OIIO_MODULE_SOURCES})
add_library(rod_lib STATIC ${ROD_LIB_SOURCES})
target_include_directories(rod_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(rod_lib PUBLIC ROD_VERSION="${PROJECT_VERSION}")
target_link_libraries(rod_lib
  PUBLIC tl::expected spdlog::spdlog fmt::fmt TBB::tbb
  PRIVATE rod_warnings ZLIB::ZLIB LibXml2::LibXml2 embree ${OpenCV_LIBS}
          nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader_double Threads::Threads)
target_include_directories(rod_lib SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)
add_library(rod_oiio MODULE ${ROD_OIIO_MODULE_SOURCES})
target_include_directories(rod_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rod_oiio PRIVATE rod_warnings OpenImageIO::OpenImageIO)
add_library(rod_image_files STATIC ${ROD_IMAGE_FILE_SOURCES})
target_link_libraries(rod_image_files PUBLIC rod_lib
                      PRIVATE rod_warnings OpenEXR::OpenEXR PNG::PNG ${CMAKE_DL_LIBS})
# Where the build puts the module; $ROD_OIIO_MODULE overrides it.
target_compile_definitions(rod_image_files PRIVATE ROD_OIIO_MODULE="$<TARGET_FILE:rod_oiio>")
add_dependencies(rod_image_files rod_oiio)
