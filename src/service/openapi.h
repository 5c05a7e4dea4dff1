// The OpenAPI 3 document of the service (GET /api/v1/openapi.json). A test checks that its paths
// and methods are exactly Routes().
#pragma once

#include <string>

namespace gaintune::service {

const std::string& OpenApiDocument();

}  // namespace gaintune::service
