// The HTTP side of the dashboard (cpp-httplib): routes, the serving thread, shared state.

#include "occ4d/dashboard/dashboard.hpp"

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <regex>
#include <thread>

namespace occ4d::dashboard {

namespace {
/// Connections served at once; more wait for a thread (each held at most a read timeout).
constexpr size_t kDashboardThreads = 48;
}  // namespace

bool isLoopbackAddress(const std::string& bind) {
  return bind == "localhost" || bind == "::1" || bind.rfind("127.", 0) == 0;
}

Status validateDashboardOptions(const DashboardOptions& o) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  if (o.bind.empty()) return fail("dashboard bind address is empty");
  if (o.port < 0 || o.port > 65535)
    return fail("dashboard port " + std::to_string(o.port) + " outside 0..65535");
  if (o.refresh_ms < 50 || o.refresh_ms > 60000)
    return fail("dashboard refresh_ms " + std::to_string(o.refresh_ms) + " outside 50..60000");
  return Status::success();
}

struct Dashboard::Impl {
  struct Image {
    double t = 0;
    uint64_t version = 0;
    std::shared_ptr<const std::string> png;
  };

  DashboardOptions options;
  httplib::Server server;
  std::thread thread;
  std::atomic<int> port{-1};
  std::atomic<bool> running{false};
  std::atomic<bool> listen_returned{false};

  std::mutex mutex;  // guards everything below
  DashboardStats stats;
  std::map<int64_t, Image> images;
  uint64_t next_version = 1;
  uint64_t image_updates = 0;

  void routes() {
    server.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(dashboardHtml(options), "text/html; charset=utf-8");
    });
    server.Get("/stats.json", [this](const httplib::Request&, httplib::Response& res) {
      std::map<int64_t, std::pair<double, uint64_t>> list;
      DashboardStats snapshot;
      {
        std::lock_guard<std::mutex> lock(mutex);
        snapshot = stats;
        for (const auto& [k, img] : images) list[k] = {img.t, img.version};
      }
      res.set_header("Cache-Control", "no-store");
      res.set_content(statsJson(snapshot, list), "application/json");
    });
    server.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
      DashboardStats snapshot;
      uint64_t updates = 0;
      {
        std::lock_guard<std::mutex> lock(mutex);
        snapshot = stats;
        updates = image_updates;
      }
      res.set_content(prometheusText(snapshot, updates), "text/plain; version=0.0.4; charset=utf-8");
    });
    server.Get(R"(/layer/(-?\d{1,19})\.png)", [this](const httplib::Request& req, httplib::Response& res) {
      int64_t key = 0;
      try {
        key = std::stoll(req.matches[1].str());
      } catch (const std::exception&) {
        res.status = 400;
        return;
      }
      std::shared_ptr<const std::string> png;
      {
        std::lock_guard<std::mutex> lock(mutex);
        auto it = images.find(key);
        if (it != images.end()) png = it->second.png;
      }
      if (!png) {
        res.status = 404;
        res.set_content("no image for layer " + std::to_string(key) + "\n", "text/plain");
        return;
      }
      res.set_header("Cache-Control", "no-store");
      // The shared buffer outlives the request even if the ingest thread replaces the image.
      res.set_content_provider(png->size(), "image/png",
                               [png](size_t offset, size_t length, httplib::DataSink& sink) {
                                 sink.write(png->data() + offset, length);
                                 return true;
                               });
    });
  }
};

Dashboard::Dashboard(DashboardOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  // httplib's default also sets SO_REUSEPORT, which lets a second server (say a second daemon)
  // bind the same port and silently take half the requests. SO_REUSEADDR alone still allows a
  // quick restart over TIME_WAIT sockets.
  impl_->server.set_socket_options([](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, reinterpret_cast<const void*>(&yes), sizeof(yes));
  });
  // Slow or half-open connections must not starve everyone else: httplib serves one connection
  // per pool thread, so a connection that sends nothing holds its thread until a read times
  // out. Short read/write/keep-alive timeouts free those threads within a second or two, and a
  // larger pool than httplib's default (8 on this machine) leaves room for real requests meanwhile.
  impl_->server.set_read_timeout(1, 0);
  impl_->server.set_write_timeout(2, 0);
  impl_->server.set_keep_alive_timeout(1);
  impl_->server.set_keep_alive_max_count(100);
  impl_->server.set_payload_max_length(64 * 1024);  // the dashboard takes no uploads
  impl_->server.new_task_queue = [] { return new httplib::ThreadPool(kDashboardThreads); };
  impl_->routes();
}

Dashboard::~Dashboard() { stop(); }

Status Dashboard::start() {
  if (!impl_->options.enabled) return Status::success();
  if (impl_->running) return Status::success();
  if (Status st = validateDashboardOptions(impl_->options); !st.ok()) return st;
  const DashboardOptions& o = impl_->options;
  int bound = -1;
  if (o.port == 0) {
    bound = impl_->server.bind_to_any_port(o.bind);
  } else if (impl_->server.bind_to_port(o.bind, o.port)) {
    bound = o.port;
  }
  if (bound <= 0)
    return Status::error("dashboard cannot bind " + o.bind + ":" + std::to_string(o.port) +
                         " (in use, or not a local address)");
  impl_->port = bound;
  impl_->running = true;
  impl_->listen_returned = false;
  impl_->thread = std::thread([this] {
    impl_->server.listen_after_bind();
    impl_->listen_returned = true;
  });
  // httplib's stop() does nothing until the listen loop runs, so a stop() right after start()
  // would leave the thread listening forever: wait until the loop runs (or has already failed).
  while (!impl_->server.is_running() && !impl_->listen_returned)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (impl_->listen_returned) {
    impl_->thread.join();
    impl_->running = false;
    return Status::error("dashboard listen loop on " + o.bind + ":" + std::to_string(bound) + " failed");
  }
  return Status::success();
}

void Dashboard::stop() {
  if (!impl_->running.exchange(false)) return;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

bool Dashboard::running() const { return impl_->running; }
int Dashboard::port() const { return impl_->port; }

void Dashboard::setStats(const DashboardStats& stats) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->stats = stats;
}

void Dashboard::setLayerImage(int64_t key, double t, std::vector<unsigned char> png) {
  auto buffer = std::make_shared<const std::string>(png.begin(), png.end());
  std::lock_guard<std::mutex> lock(impl_->mutex);
  Impl::Image& img = impl_->images[key];
  img.t = t;
  img.version = impl_->next_version++;
  img.png = std::move(buffer);
  ++impl_->image_updates;
}

void Dashboard::removeLayer(int64_t key) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->images.erase(key);
}

}  // namespace occ4d::dashboard
