# libFuzzer targets, one per *_fuzz.cpp (each named after its file). Needs clang: use the
# "fuzz" preset (clang++-14). Run e.g.
#   fuzz/make_seed_corpus.sh build/fuzz/corpus/radiance_parser
#   build/fuzz/fuzz/radiance_parser_fuzz -max_total_time=600 -dict=fuzz/radiance_parser.dict \
#       build/fuzz/corpus/radiance_parser
#   build/fuzz/fuzz/exr_fuzz -max_total_time=600 build/fuzz/corpus/exr   (seeds: EXR files)
#   build/fuzz/fuzz/cal_program_fuzz -max_total_time=600 -dict=fuzz/cal_program.dict DIR
#       (seeds: the shared scenes' .cal files)
#   build/fuzz/fuzz/scene_build_fuzz -max_total_time=600 -dict=fuzz/radiance_parser.dict DIR
#       (seeds: radiance_parser's corpus and scenes/*/*.rad; builds the Scene, traces rays)
#   build/fuzz/fuzz/bsdf_xml_fuzz -max_total_time=600 -dict=fuzz/bsdf_xml.dict DIR
#       (seeds: BSDF XML files, e.g. Radiance's test/renders/sawtooth.xml)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ROD_BUILD_FUZZ needs clang (cmake --preset fuzz)")
endif()

# librod gets coverage instrumentation and the sanitizers; whatever links it links the
# sanitizer runtimes too.
set(ROD_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
target_compile_options(rod_lib PRIVATE -fsanitize=fuzzer-no-link ${ROD_FUZZ_SANITIZERS})
target_compile_options(rod_image_files PRIVATE -fsanitize=fuzzer-no-link ${ROD_FUZZ_SANITIZERS})
target_link_options(rod_lib INTERFACE -fsanitize=address,undefined)

file(GLOB ROD_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${ROD_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${ROD_FUZZ_SANITIZERS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE rod_lib rod_warnings)
endforeach()
# The farm's job specs: protobuf parsing and the scheduler's checks (rod_farm).
target_link_libraries(job_spec_fuzz PRIVATE rod_farm)
# EXR files through image_io's OpenEXR reader.
target_link_libraries(exr_fuzz PRIVATE rod_image_files)
