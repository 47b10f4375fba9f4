# nlohmann-json (Debian: nlohmann-json3-dev). Dataset JSON files and our outputs.
if(TARGET nlohmann_json::nlohmann_json)
  return()
endif()
find_package(nlohmann_json 3 REQUIRED)
