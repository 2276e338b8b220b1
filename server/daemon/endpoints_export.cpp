// The export endpoint, on the planning pool. The DDS side only: each request is decoded
// (request_validation.hpp), answered by ExportService (export_service.hpp: layers written under
// config().export_dir as PCD / PLY / .bt / .ot, or PCD bytes streamed back; no DDS) and its
// answer converted into the reply.

#include <spdlog/spdlog.h>

#include <memory>

#include "endpoints.hpp"
#include "export_service.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

void registerExportEndpoint(Occ4dServer& server) {
  auto service = std::make_shared<const ExportService>(server.map(), server.config());
  auto export_ep = std::make_shared<size_t>(0);
  *export_ep = server.addEndpoint(
      {transport::kExportRequestTopic, &occ4d_msgs_ExportRequest_desc, transport::kExportReplyTopic,
       &occ4d_msgs_ExportReply_desc,
       [&server, export_ep, service](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         auto q = std::make_shared<ExportQuery>();
         RequestVerdict v = decodeExport(*static_cast<const occ4d_msgs_ExportRequest*>(sample),
                                         server.config().requests, q.get());
         return [&server, export_ep, service, meta, q, v]() {
           ExportAnswer a;
           if (v)
             a = service->exportLayers(*q);
           else
             a.fail(ReplyStatus::kBadRequest, v.error);
           if (!a.ok()) {
             ++server.stats().bad_requests;
             spdlog::info("export request from '{}' refused: {}", meta.client_id, a.error);
           }
           occ4d_msgs_ExportReply reply{};
           std::vector<char*> written_ptrs;
           for (auto& w : a.written) written_ptrs.push_back(const_cast<char*>(w.c_str()));
           std::vector<occ4d_msgs_StreamedLayer> layers_msg;
           for (auto& s : a.streamed) {
             occ4d_msgs_StreamedLayer m{};
             m.key = s.key;
             m.t = s.t;
             m.format = const_cast<char*>(s.format.c_str());
             m.data._buffer = reinterpret_cast<uint8_t*>(s.bytes.data());
             m.data._length = m.data._maximum = uint32_t(s.bytes.size());
             m.data._release = false;
             layers_msg.push_back(m);
           }
           reply.header = replyHeader(meta, a.status, a.error);
           setSeq(reply.written, written_ptrs);
           setSeq(reply.layers, layers_msg);
           server.reply(*export_ep, meta, &reply);
         };
       },
       /*heavy=*/true});
}

}  // namespace occ4d::server
