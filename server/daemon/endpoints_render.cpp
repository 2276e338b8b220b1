// The render endpoint, on the planning pool. The DDS side only: each request is decoded
// (request_validation.hpp), answered by ExportService::render (export_service.hpp: a BEV PNG of
// one layer, a strip PNG or a GIF of several; no DDS) and its answer converted into the reply.

#include <spdlog/spdlog.h>

#include <memory>

#include "endpoints.hpp"
#include "export_service.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

void registerRenderEndpoint(Occ4dServer& server) {
  auto service = std::make_shared<const ExportService>(server.map(), server.config());
  auto render_ep = std::make_shared<size_t>(0);
  *render_ep = server.addEndpoint(
      {transport::kRenderRequestTopic, &occ4d_msgs_RenderRequest_desc, transport::kRenderReplyTopic,
       &occ4d_msgs_RenderReply_desc,
       [&server, render_ep, service](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         RenderQuery q;
         RequestVerdict v = decodeRender(*static_cast<const occ4d_msgs_RenderRequest*>(sample),
                                         server.config().requests, &q);
         return [&server, render_ep, service, meta, q, v]() {
           RenderAnswer a;
           if (v)
             a = service->render(q);
           else
             a.fail(ReplyStatus::kBadRequest, v.error);
           if (!a.ok()) {
             ++server.stats().bad_requests;
             spdlog::info("render request from '{}' refused: {}", meta.client_id, a.error);
           }
           occ4d_msgs_RenderReply reply{};
           reply.header = replyHeader(meta, a.status, a.error);
           setSeq(reply.data, a.data);
           reply.mime = const_cast<char*>(a.mime.c_str());
           server.reply(*render_ep, meta, &reply);
         };
       },
       /*heavy=*/true});
}

}  // namespace occ4d::server
