// The files of the web page (src/service/web/), Chart.js (Debian's libjs-chart.js) and the
// shipped problems (problems/*.json), embedded in the binary at build time (cmake/ block at the
// end of CMakeLists.txt generates web_assets.cc).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace gaintune::service {

struct WebAsset {
  const char* path;          // URL path: "/", "/app.js", "/problems/kubota-m110x.json"
  const char* content_type;
  const unsigned char* data;
  std::size_t size;
};

// nullptr when no asset has that path.
const WebAsset* FindWebAsset(const std::string& path);
// The URL paths of every asset.
std::vector<std::string> WebAssetPaths();

}  // namespace gaintune::service
