// Every request endpoint of occ4d-server, registered in one place (the order is the order of
// their topics in the server's endpoint table).

#include "endpoints.hpp"

namespace occ4d::server {

void registerEndpoints(Occ4dServer& server, ForecastRunner* forecaster) {
  registerQueryEndpoints(server);
  registerPlanEndpoints(server, forecaster);
  registerExportEndpoint(server);
  registerRenderEndpoint(server);
}

}  // namespace occ4d::server
