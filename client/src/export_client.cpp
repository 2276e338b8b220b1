#include "occ4d/client/export.hpp"

#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "dds_util.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_export.h"

namespace occ4d::client {

namespace {

struct ExportReplyData {
  int32_t status = 0;
  std::string error;
  std::vector<std::string> written;
  std::vector<StreamedLayer> layers;
  RenderedImage image;
};

}  // namespace

struct ExportClient::Impl {
  Options options;
  std::chrono::milliseconds call_timeout;
  std::string id;
  detail::Domain domain;
  detail::Channel exporter, renderer;
  dds_entity_t guard = 0;
  std::atomic<uint64_t> next_seq{1};
  std::mutex mutex;
  std::condition_variable cv;
  std::map<uint64_t, ExportReplyData> replies;
  std::thread receiver;
  std::atomic<bool> running{true};

  Impl(Options o, std::chrono::milliseconds call)
      : options(std::move(o)), call_timeout(call),
        id(options.client_id.empty() ? transport::makeClientId() : options.client_id), domain(options, id) {
    exporter = domain.channel(&occ4d_msgs_ExportRequest_desc, transport::kExportRequestTopic,
                              &occ4d_msgs_ExportReply_desc, transport::kExportReplyTopic);
    renderer = domain.channel(&occ4d_msgs_RenderRequest_desc, transport::kRenderRequestTopic,
                              &occ4d_msgs_RenderReply_desc, transport::kRenderReplyTopic);
    guard = dds_create_guardcondition(domain.participant);
    for (detail::Channel* c : {&exporter, &renderer})
      if (!detail::waitForMatch(c->request_writer, options.timeout))
        throw Error(Error::Kind::kNoServer,
                    "no occ4d-server with export support answered on DDS domain " + std::to_string(options.domain_id) +
                        " within " + std::to_string(options.timeout.count()) +
                        " ms; is occ4d-server running with the same --domain?");
    receiver = std::thread([this] { receive(); });
  }

  ~Impl() {
    running = false;
    dds_set_guardcondition(guard, true);
    if (receiver.joinable()) receiver.join();
  }

  template <typename Msg, typename Fn>
  void takeAll(dds_entity_t reader, Fn&& convert) {
    void* samples[4];
    dds_sample_info_t infos[4];
    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(reader, samples, infos, 4, 4);
      if (n <= 0) return;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const Msg& m = *static_cast<const Msg*>(samples[i]);
        if (!m.header.client_id || id != m.header.client_id) continue;
        ExportReplyData r;
        r.status = m.header.status;
        r.error = m.header.error ? m.header.error : "";
        convert(m, &r);
        {
          std::lock_guard lock(mutex);
          replies[m.header.seq] = std::move(r);
        }
        cv.notify_all();
      }
      dds_return_loan(reader, samples, n);
    }
  }

  void receive() {
    const dds_entity_t ws = dds_create_waitset(domain.participant);
    dds_waitset_attach(ws, exporter.read_condition, 0);
    dds_waitset_attach(ws, renderer.read_condition, 1);
    dds_waitset_attach(ws, guard, 2);
    while (running) {
      dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(500));
      if (!running) break;
      takeAll<occ4d_msgs_ExportReply>(exporter.reply_reader, [](const occ4d_msgs_ExportReply& m, ExportReplyData* r) {
        for (uint32_t i = 0; i < m.written._length; ++i)
          r->written.emplace_back(m.written._buffer[i] ? m.written._buffer[i] : "");
        for (uint32_t i = 0; i < m.layers._length; ++i) {
          const auto& l = m.layers._buffer[i];
          StreamedLayer s;
          s.key = l.key;
          s.t = l.t;
          s.format = l.format ? l.format : "";
          s.bytes.assign(l.data._buffer, l.data._buffer + l.data._length);
          r->layers.push_back(std::move(s));
        }
      });
      takeAll<occ4d_msgs_RenderReply>(renderer.reply_reader, [](const occ4d_msgs_RenderReply& m, ExportReplyData* r) {
        r->image.bytes.assign(m.data._buffer, m.data._buffer + m.data._length);
        r->image.mime = m.mime ? m.mime : "";
      });
    }
    dds_delete(ws);
  }

  template <typename Msg>
  uint64_t send(const detail::Channel& c, Msg& msg) {
    const uint64_t seq = next_seq++;
    msg.header.client_id = const_cast<char*>(id.c_str());
    msg.header.seq = seq;
    const dds_return_t rc = dds_write(c.request_writer, &msg);
    if (rc < 0) throw Error(Error::Kind::kServer, std::string("cannot send request: ") + dds_strretcode(rc));
    return seq;
  }

  ExportReplyData wait(uint64_t seq, const char* what) {
    std::unique_lock lock(mutex);
    if (!cv.wait_for(lock, call_timeout, [&] { return replies.count(seq) > 0; }))
      throw Error(Error::Kind::kTimeout, std::string("no ") + what + " reply from occ4d-server within " +
                                             std::to_string(call_timeout.count()) + " ms (request " +
                                             std::to_string(seq) + ")");
    ExportReplyData r = std::move(replies[seq]);
    replies.erase(seq);
    if (r.status != 0)
      throw Error(r.status == 1 ? Error::Kind::kBadRequest : Error::Kind::kServer,
                  std::string(what) + " request refused: " + r.error);
    return r;
  }

  ExportReplyData exportCall(const ExportOptions& o, bool stream) {
    occ4d_msgs_ExportRequest req{};
    std::vector<int64_t> keys = o.keys;
    req.layer_keys._buffer = keys.data();
    req.layer_keys._length = req.layer_keys._maximum = uint32_t(keys.size());
    req.relative_keys = o.relative;
    req.ego_frame = o.ego_frame;
    std::vector<char*> formats;
    for (const auto& f : o.formats) formats.push_back(const_cast<char*>(f.c_str()));
    req.formats._buffer = formats.data();
    req.formats._length = req.formats._maximum = uint32_t(formats.size());
    req.name_prefix = const_cast<char*>(o.prefix.c_str());
    req.stream = stream;
    return wait(send(exporter, req), "export");
  }
};

ExportClient::ExportClient(Options options, std::chrono::milliseconds call_timeout)
    : impl_(std::make_unique<Impl>(std::move(options), call_timeout)) {}
ExportClient::~ExportClient() = default;

std::vector<std::string> ExportClient::exportLayers(const ExportOptions& options) {
  return impl_->exportCall(options, false).written;
}

std::vector<StreamedLayer> ExportClient::streamLayers(const ExportOptions& options) {
  return impl_->exportCall(options, true).layers;
}

RenderedImage ExportClient::renderImage(const RenderOptions& o) {
  occ4d_msgs_RenderRequest req{};
  std::vector<int64_t> keys = o.keys;
  req.layer_keys._buffer = keys.data();
  req.layer_keys._length = req.layer_keys._maximum = uint32_t(keys.size());
  req.relative_keys = o.relative;
  req.mode = const_cast<char*>(o.mode.c_str());
  req.range_m = o.range_m;
  req.px_per_m = o.px_per_m;
  return impl_->wait(impl_->send(impl_->renderer, req), "render").image;
}

std::vector<uint8_t> ExportClient::render(const RenderOptions& options) { return renderImage(options).bytes; }

}  // namespace occ4d::client
