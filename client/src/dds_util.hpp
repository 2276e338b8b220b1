#pragma once
// Client-side DDS plumbing: a participant whose reply subscriber sits in this client process's
// own partition (client id and a random session), and request/reply channel pairs. A reply is
// accepted only if it carries this client's id, session, an awaited seq and that request's random
// nonce, and comes from a participant that reads this channel's requests (a server).

#include <dds/dds.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <initializer_list>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <utility>

#include "occ4d/client/types.hpp"
#include "occ4d/model/reply_status.hpp"
#include "occ4d/transport/participant.hpp"

namespace occ4d::client::detail {

/// The client's Error for a reply status other than ok: the one mapping from ReplyStatus to
/// Error::Kind and its message ("<what> request refused: ...", "... not ready: ...").
inline Error errorOf(ReplyStatus status, const char* what, const std::string& error) {
  switch (status) {
    case ReplyStatus::kBadRequest:
      return Error(Error::Kind::kBadRequest, std::string(what) + " request refused: " + error);
    case ReplyStatus::kNotReady:
      return Error(Error::Kind::kNotReady, std::string(what) + " request: server " +
                                               std::string(replyStatusName(status)) + ": " + error);
    case ReplyStatus::kCancelled:
      return Error(Error::Kind::kCancelled, std::string(what) + " request " + error);
    case ReplyStatus::kOk:
    case ReplyStatus::kServerError:
      break;
  }
  return Error(Error::Kind::kServer, std::string(what) + " request failed: " + error);
}

struct Channel {
  dds_entity_t request_writer = 0;
  dds_entity_t reply_reader = 0;
  dds_entity_t read_condition = 0;
};

/// The longest call or connect timeout: one day. A longer one (milliseconds::max() meant as
/// "forever", or a float infinity converted to INT64_MIN) overflows the steady_clock deadline
/// and every call failed at once "within -9223372036854775808 ms" (issue 30).
inline constexpr std::chrono::milliseconds kMaxTimeout = std::chrono::hours(24);

/// Throws Error(kBadRequest) unless `value` is in 1 ms..kMaxTimeout (or 0 when `zero_means`
/// names what 0 stands for).
inline void checkTimeout(const char* name, std::chrono::milliseconds value,
                         const char* zero_means = nullptr) {
  if (value.count() > 0 && value <= kMaxTimeout) return;
  if (value.count() == 0 && zero_means) return;
  throw Error(Error::Kind::kBadRequest,
              std::string(name) + " must be in " + (zero_means ? "0" : "1") + ".." +
                  std::to_string(kMaxTimeout.count()) + " ms (24 h" +
                  (zero_means ? std::string("; 0 = ") + zero_means : std::string()) + "), got " +
                  std::to_string(value.count()) +
                  " ms; give a finite wait, and retry the call to wait longer");
}

/// `options`, its timeouts checked (checkTimeout).
inline Options checkedOptions(Options options) {
  checkTimeout("Options.timeout", options.timeout);
  checkTimeout("Options.connect_timeout", options.connect_timeout, "Options.timeout");
  return options;
}

/// The client id of `options` (or a fresh one), refused here if the server would refuse it.
inline std::string checkedClientId(const Options& options) {
  if (options.client_id.empty()) return transport::makeClientId();
  if (const occ4d::Status st = transport::isValidClientId(options.client_id); !st.ok())
    throw Error(Error::Kind::kBadRequest, "Options.client_id is refused: " + st.message);
  return options.client_id;
}

class Domain {
 public:
  Domain(const Options& options, const std::string& client_id, uint64_t session)
      : request_lifespan(options.timeout) {
    const occ4d::StatusOr<dds_entity_t> joined =
        transport::joinDomain(options.domain_id, options.builtin_config);
    if (!joined.ok()) throw Error(Error::Kind::kNoServer, joined.status().message);
    participant = *joined;
    dds_qos_t* sqos = dds_create_qos();
    const std::string partition = transport::replyPartition(client_id, session);
    const char* parts[] = {partition.c_str()};
    dds_qset_partition(sqos, 1, parts);
    reply_subscriber = dds_create_subscriber(participant, sqos, nullptr);
    dds_delete_qos(sqos);
  }
  /// A participant that reads no replies (publishers): any session will do, and an id the server
  /// would refuse is replaced (it only names the unused reply partition).
  Domain(const Options& options, const std::string& client_id)
      : Domain(options, transport::isValidClientId(client_id).ok() ? client_id : transport::makeClientId(),
               transport::randomU64()) {}
  ~Domain() { dds_delete(participant); }
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;

  dds_entity_t topic(const dds_topic_descriptor_t* desc, const char* name) {
    const dds_entity_t t = dds_create_topic(participant, desc, name, nullptr, nullptr);
    if (t < 0)
      throw Error(Error::Kind::kServer,
                  std::string("cannot create topic ") + name + ": " + dds_strretcode(t));
    return t;
  }

  Channel channel(const dds_topic_descriptor_t* req_desc, const char* req_name,
                  const dds_topic_descriptor_t* rep_desc, const char* rep_name) {
    Channel c;
    // A request waits in the writer's history as long as its caller waits for the answer, for a
    // server whose reader matches late (discovery on a busy host, a restarted server).
    dds_qos_t* wq = transport::makeRequestQos(request_lifespan);
    c.request_writer = dds_create_writer(participant, topic(req_desc, req_name), wq, nullptr);
    dds_delete_qos(wq);
    dds_qos_t* rq = transport::makeQos(transport::Stream::kReplies);
    c.reply_reader = dds_create_reader(reply_subscriber, topic(rep_desc, rep_name), rq, nullptr);
    dds_delete_qos(rq);
    c.read_condition = dds_create_readcondition(c.reply_reader, DDS_ANY_STATE);
    // The reader itself wakes the receiver's waitset when a writer matches: its participant is
    // looked up while it is matched (ReplyBook::noteWriters), not when its reply is taken, by
    // which time a server that wrote "shutting down" and exited is gone.
    dds_set_status_mask(c.reply_reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
    return c;
  }

  dds_entity_t participant = 0;
  dds_entity_t reply_subscriber = 0;
  /// The lifespan of the requests of channels created from now on: the calls' timeout.
  std::chrono::milliseconds request_lifespan;
};

/// Waits until `writer` is matched by at least one reader (a server), up to `timeout`.
/// A timeout above kMaxTimeout waits kMaxTimeout (a larger one would overflow the deadline).
inline bool waitForMatch(dds_entity_t writer, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + std::min(timeout, kMaxTimeout);
  for (;;) {
    dds_publication_matched_status_t st;
    if (dds_get_publication_matched_status(writer, &st) == DDS_RETCODE_OK && st.current_count > 0)
      return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

/// The same for a reader: true once a writer is matched.
inline bool waitForReaderMatch(dds_entity_t reader, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + std::min(timeout, kMaxTimeout);
  for (;;) {
    dds_subscription_matched_status_t st;
    if (dds_get_subscription_matched_status(reader, &st) == DDS_RETCODE_OK && st.current_count > 0)
      return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

/// Throws Error(kNoServer) unless every channel's request writer is matched by a server within
/// options.connect_timeout (or timeout); `what` names the server ("occ4d-server", "occ4d-server
/// with export support").
inline void requireServer(std::initializer_list<const Channel*> channels, const Options& options,
                          const char* what) {
  const std::chrono::milliseconds budget =
      options.connect_timeout.count() > 0 ? options.connect_timeout : options.timeout;
  for (const Channel* c : channels)
    if (!waitForMatch(c->request_writer, budget))
      throw Error(Error::Kind::kNoServer, std::string("no ") + what + " answered on DDS domain " +
                                              std::to_string(options.domain_id) + " within " +
                                              std::to_string(budget.count()) +
                                              " ms; is occ4d-server running with the same --domain?");
}

/// Request/reply correlation for one client (Cyclone DDS 0.10 has no RPC): each request carries
/// this client's id and the next sequence number; the receiver thread stores the replies meant
/// for this client by sequence number, and each caller waits for its own. A reply nobody waits
/// for any more (its call timed out or was cancelled) is dropped on arrival. `Data` is the
/// client's converted reply, with `status` and `error` from the reply header.
template <typename Data>
class ReplyBook {
 public:
  enum class WaitEnd { kReplied, kTimedOut, kCancelled };

  ReplyBook(std::string client_id, uint64_t session) : id_(std::move(client_id)), session_(session) {}
  const std::string& id() const { return id_; }
  uint64_t session() const { return session_; }
  /// Replies dropped because they were not this client's (wrong session or nonce, or not from a
  /// server): a buggy or hostile peer writing into this client's partition.
  uint64_t foreignReplies() const { return foreign_.load(); }

  /// How long send() waits for a server when none reads the channel's requests (server killed
  /// and not yet back); 0 = send anyway.
  void setServerWait(std::chrono::milliseconds wait, int domain_id) {
    server_wait_ = wait;
    domain_id_ = domain_id;
  }

  /// Notices a server that went away (its reader unmatched: lease expired) and one that came
  /// back, says so on stderr once each time, and waits (bounded) for one to send to.
  void ensureServer(const Channel& c) {
    auto matched = [&] {
      dds_publication_matched_status_t st{};
      return dds_get_publication_matched_status(c.request_writer, &st) == DDS_RETCODE_OK &&
             st.current_count > 0;
    };
    if (matched()) {
      if (lost_.exchange(false))
        std::fprintf(stderr, "occ4d client %s: reconnected to occ4d-server\n", id_.c_str());
      return;
    }
    if (!lost_.exchange(true))
      std::fprintf(stderr,
                   "occ4d client %s: lost occ4d-server (no server reads requests on DDS domain %d); "
                   "waiting for it to come back\n",
                   id_.c_str(), domain_id_);
    const auto deadline = std::chrono::steady_clock::now() + server_wait_;
    while (std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (matched()) {
        lost_ = false;
        std::fprintf(stderr, "occ4d client %s: reconnected to occ4d-server\n", id_.c_str());
        return;
      }
    }
    throw Error(Error::Kind::kNoServer, "no occ4d-server on DDS domain " + std::to_string(domain_id_) +
                                            " within " + std::to_string(server_wait_.count()) +
                                            " ms (it went away; this client reconnects when one is back)");
  }

  template <typename Msg>
  uint64_t send(const Channel& c, Msg& msg) {
    if (server_wait_.count() > 0) ensureServer(c);
    noteServers(c);
    const uint64_t seq = next_seq_++;
    const uint64_t nonce = transport::randomU64();
    msg.header.client_id = const_cast<char*>(id_.c_str());
    msg.header.session = session_;
    msg.header.seq = seq;
    msg.header.nonce = nonce;
    {
      std::lock_guard lock(mutex_);
      awaited_[seq] = nonce;
    }
    const dds_return_t rc = dds_write(c.request_writer, &msg);
    if (rc < 0) {
      std::lock_guard lock(mutex_);
      awaited_.erase(seq);
      throw Error(Error::Kind::kServer, std::string("cannot send request: ") + dds_strretcode(rc));
    }
    return seq;
  }

  /// Takes every sample waiting on `reader`, converts those awaited by this client with
  /// convert(const Msg&, Data*) and stores them. Called by the receiver thread.
  template <typename Msg, typename Fn>
  void takeAll(const Channel& channel, Fn&& convert) {
    const dds_entity_t reader = channel.reply_reader;
    noteWriters(channel);
    constexpr int kBatch = 16;
    void* samples[kBatch];
    dds_sample_info_t infos[kBatch];
    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(reader, samples, infos, kBatch, kBatch);
      if (n <= 0) return;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const Msg& m = *static_cast<const Msg*>(samples[i]);
        if (!m.header.client_id || id_ != m.header.client_id || m.header.session != session_) {
          noteForeign("another client's id or session");
          continue;
        }
        {
          std::lock_guard lock(mutex_);
          auto it = awaited_.find(m.header.seq);
          if (it == awaited_.end()) continue;  // a late reply to an abandoned call
          if (it->second != m.header.nonce) {
            noteForeign("a wrong nonce for request " + std::to_string(m.header.seq));
            continue;
          }
        }
        if (!fromServer(channel, infos[i].publication_handle)) {
          noteForeign("a writer whose participant does not read this client's requests");
          continue;
        }
        Data d;
        d.status = m.header.status;
        d.error = m.header.error ? m.header.error : "";
        convert(m, &d);
        {
          std::lock_guard lock(mutex_);
          if (awaited_.count(m.header.seq)) replies_[m.header.seq] = std::move(d);
        }
        cv_.notify_all();
      }
      dds_return_loan(reader, samples, n);
    }
  }

  /// Waits for the reply to `seq` until it comes (stored in *out), `timeout` passes, or `cancel`
  /// (may be null) is cancelled. Either way the call stops waiting for `seq`.
  WaitEnd waitFor(uint64_t seq, std::chrono::milliseconds timeout, const CancelToken* cancel, Data* out) {
    // A token is polled: cancel() may come from a signal handler, which cannot notify.
    constexpr std::chrono::milliseconds kCancelPoll{10};
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::unique_lock lock(mutex_);
    for (;;) {
      auto it = replies_.find(seq);
      if (it != replies_.end()) {
        *out = std::move(it->second);
        replies_.erase(it);
        awaited_.erase(seq);
        return WaitEnd::kReplied;
      }
      const auto now = std::chrono::steady_clock::now();
      const bool cancelled = cancel && cancel->cancelled();
      if (cancelled || now >= deadline) {
        awaited_.erase(seq);
        return cancelled ? WaitEnd::kCancelled : WaitEnd::kTimedOut;
      }
      cv_.wait_until(lock, cancel ? std::min(deadline, now + kCancelPoll) : deadline);
    }
  }

  /// Stops waiting for `seq` without waiting: its reply will be dropped on arrival.
  void abandon(uint64_t seq) {
    std::lock_guard lock(mutex_);
    awaited_.erase(seq);
    replies_.erase(seq);
  }

  /// The reply to request `seq` (`what` names it in errors); throws Error on timeout or refusal.
  Data wait(uint64_t seq, const char* what, std::chrono::milliseconds timeout) {
    Data d;
    if (waitFor(seq, timeout, nullptr, &d) != WaitEnd::kReplied) throw timedOut(seq, what, timeout, "");
    return checked(std::move(d), what);
  }

  static Error timedOut(uint64_t seq, const char* what, std::chrono::milliseconds timeout,
                        const std::string& more) {
    return Error(Error::Kind::kTimeout, std::string("no ") + what + " reply from occ4d-server within " +
                                            std::to_string(timeout.count()) + " ms (request " +
                                            std::to_string(seq) + ")" + more);
  }

  /// `d` if the server answered it, else the Error its status means (errorOf).
  static Data checked(Data d, const char* what) {
    const ReplyStatus status = replyStatusFromWire(d.status);
    if (status == ReplyStatus::kOk) return d;
    throw errorOf(status, what, d.error);
  }

 private:
  /// True if the writer of a reply belongs to a participant that reads (or read, when this
  /// client sent a request) this client's requests: the server. Both halves are remembered from
  /// when they were matched, because a server that answers and exits at once (SIGTERM answering
  /// queued work) is unmatched by the time its last replies are taken. Cached per writer.
  bool fromServer(const Channel& c, dds_instance_handle_t publication) {
    if (server_writers_.count(publication)) return true;
    uint64_t participant = 0;
    if (auto w = writer_participant_.find(publication); w != writer_participant_.end()) {
      participant = w->second;
    } else if (dds_builtintopic_endpoint_t* ep =
                   dds_get_matched_publication_data(c.reply_reader, publication)) {
      participant = ep->participant_instance_handle;
      dds_builtintopic_free_endpoint(ep);
    }
    if (participant == 0) return false;
    bool server = false;
    {
      std::lock_guard lock(mutex_);
      server = server_participants_.count(participant) != 0;
    }
    if (!server) server = readersOf(c.request_writer).count(participant) != 0;  // matched since the send
    if (server) {
      if (server_writers_.size() > kMaxRemembered) server_writers_.clear();
      server_writers_.insert(publication);  // writers not yet known are asked again
    }
    return server;
  }

  /// The participants of the readers matched with `writer` now.
  static std::set<uint64_t> readersOf(dds_entity_t writer) {
    std::set<uint64_t> out;
    dds_instance_handle_t handles[64];
    const dds_return_t n = dds_get_matched_subscriptions(writer, handles, 64);
    for (dds_return_t i = 0; i < n && i < 64; ++i)
      if (dds_builtintopic_endpoint_t* ep = dds_get_matched_subscription_data(writer, handles[i])) {
        out.insert(ep->participant_instance_handle);
        dds_builtintopic_free_endpoint(ep);
      }
    return out;
  }

  /// Remembers the participants reading `c`'s requests whenever its matches changed (send()).
  void noteServers(const Channel& c) {
    dds_publication_matched_status_t st{};
    if (dds_get_publication_matched_status(c.request_writer, &st) != DDS_RETCODE_OK) return;
    std::lock_guard lock(mutex_);
    uint32_t& seen = request_matches_[c.request_writer];
    if (st.total_count == seen && seen != 0) return;
    seen = st.total_count;
    if (server_participants_.size() > kMaxRemembered) server_participants_.clear();
    for (uint64_t p : readersOf(c.request_writer)) server_participants_.insert(p);
  }

  /// Remembers the participant of every writer matched with `c`'s reply reader whenever its
  /// matches changed (receiver thread, woken by the match).
  void noteWriters(const Channel& c) {
    dds_subscription_matched_status_t st{};
    if (dds_get_subscription_matched_status(c.reply_reader, &st) != DDS_RETCODE_OK) return;
    uint32_t& seen = reply_matches_[c.reply_reader];
    if (st.total_count == seen) return;
    seen = st.total_count;
    if (writer_participant_.size() > kMaxRemembered) writer_participant_.clear();
    dds_instance_handle_t handles[64];
    const dds_return_t n = dds_get_matched_publications(c.reply_reader, handles, 64);
    for (dds_return_t i = 0; i < n && i < 64; ++i) {
      if (writer_participant_.count(handles[i])) continue;
      if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(c.reply_reader, handles[i])) {
        writer_participant_[handles[i]] = ep->participant_instance_handle;
        dds_builtintopic_free_endpoint(ep);
      }
    }
  }

  void noteForeign(const std::string& why) {
    if (foreign_.fetch_add(1) == 0)
      std::fprintf(stderr,
                   "occ4d client %s: dropped a reply with %s (another process writes into this client's "
                   "reply partition)\n",
                   id_.c_str(), why.c_str());
  }

  std::string id_;
  uint64_t session_;
  std::atomic<uint64_t> next_seq_{1};
  std::atomic<uint64_t> foreign_{0};
  std::atomic<bool> lost_{false};
  std::chrono::milliseconds server_wait_{0};
  int domain_id_ = 0;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<uint64_t, uint64_t> awaited_;  // seq -> nonce
  std::map<uint64_t, Data> replies_;
  static constexpr size_t kMaxRemembered = 4096;  // writers and servers come and go: bounded
  // Receiver thread only:
  std::set<dds_instance_handle_t> server_writers_;
  std::map<dds_instance_handle_t, uint64_t> writer_participant_;
  std::map<dds_entity_t, uint32_t> reply_matches_;  // reply reader -> total matches seen
  // Under mutex_ (send() runs on the callers' threads):
  std::set<uint64_t> server_participants_;
  std::map<dds_entity_t, uint32_t> request_matches_;  // request writer -> total matches seen
};

}  // namespace occ4d::client::detail
