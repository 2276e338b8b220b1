// The render endpoint, on the planning pool. The DDS side only: each request is decoded
// (request_validation.hpp), answered by ExportService::render (export_service.hpp: a BEV PNG of
// one layer, a strip PNG or a GIF of several; no DDS) and its answer converted into the reply
// (addServiceEndpoint, endpoints.hpp).

#include <memory>

#include "endpoints.hpp"
#include "export_service.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

void registerRenderEndpoint(Occ4dServer& server) {
  auto service = std::make_shared<const ExportService>(server.map(), server.config());
  addServiceEndpoint(
      server,
      {transport::kRenderRequestTopic, &occ4d_msgs_RenderRequest_desc, transport::kRenderReplyTopic,
       &occ4d_msgs_RenderReply_desc, nullptr, /*heavy=*/true},
      decodeRender, [service](const RenderQuery& q) { return service->render(q); },
      [](const RenderQuery&, std::string why) { return refusedAnswer<RenderOutcome>(std::move(why)); },
      [](RenderOutcome& a, const RequestMeta& meta, const auto& send) {
        occ4d_msgs_RenderReply reply{};
        reply.header = replyHeader(meta, a.status, a.error);
        setSeq(reply.data, a.data);
        reply.mime = a.mime.data();
        send(&reply, a.data.size());
      },
      "render");
}

}  // namespace occ4d::server
