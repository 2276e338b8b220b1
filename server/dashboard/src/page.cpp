// The dashboard page: static HTML + a small script that polls /stats.json and swaps an image only
// when its version changed (so the browser does not re-download unchanged layers).

#include <string>

#include "occ4d/dashboard/dashboard.hpp"

namespace occ4d::dashboard {

namespace {
std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

constexpr const char* kPage = R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>@TITLE@ dashboard</title>
<style>
 body{background:#16181c;color:#e6e6e6;font:14px/1.4 system-ui,sans-serif;margin:16px}
 h1{font-size:20px;margin:0 0 12px} h1 small{color:#8a8f98;font-weight:normal}
 #stats{border-collapse:collapse;margin-bottom:16px}
 #stats td{padding:3px 14px 3px 0} #stats td:first-child{color:#8a8f98}
 #layers{display:flex;flex-wrap:wrap;gap:12px}
 figure{margin:0;background:#202329;padding:6px;border-radius:4px}
 figure img{display:block;width:320px;height:320px;image-rendering:pixelated;background:#1c1c1c}
 figcaption{color:#b8bcc4;font-size:12px;padding-top:4px}
 #status{color:#8a8f98;font-size:12px}
</style></head>
<body data-image-updates="0" data-polls="0">
<h1>@TITLE@ <small>4D occupancy time layers</small></h1>
<table id="stats"><tbody></tbody></table>
<div id="layers"></div>
<p id="status">connecting…</p>
<script>
const REFRESH_MS = @REFRESH@;
const shown = new Map();  // layer key -> version on screen
function row(name, value) { return '<tr><td>' + name + '</td><td>' + value + '</td></tr>'; }
function fmt(x, d) { return Number(x).toFixed(d); }
async function poll() {
  try {
    const s = await (await fetch('/stats.json', {cache: 'no-store'})).json();
    let rej = Object.entries(s.rejected_frames_total).map(([r, n]) => r + ': ' + n).join(', ') || 'none';
    document.querySelector('#stats tbody').innerHTML =
      row('frames fused', s.frames_fused_total) +
      row('queries/s', fmt(s.queries_per_second, 1)) +
      row('latency p50 / p99', fmt(s.query_latency_p50_ms, 2) + ' / ' + fmt(s.query_latency_p99_ms, 2) + ' ms') +
      row('rejected inputs', rej) +
      row('layers', s.layers.length) +
      row('uptime', fmt(s.uptime_s, 0) + ' s');
    const box = document.getElementById('layers');
    const keys = new Set(s.images.map(i => String(i.key)));
    for (const [key] of shown) if (!keys.has(key)) { document.getElementById('layer-' + key)?.remove(); shown.delete(key); }
    for (const img of s.images) {
      const key = String(img.key);
      let fig = document.getElementById('layer-' + key);
      if (!fig) {
        fig = document.createElement('figure');
        fig.id = 'layer-' + key;
        fig.innerHTML = '<img alt="layer ' + key + '"><figcaption></figcaption>';
        fig.querySelector('img').onload = () => {
          document.body.dataset.imageUpdates = Number(document.body.dataset.imageUpdates) + 1;
        };
        box.appendChild(fig);
      }
      // Named by offset from the present (as /metrics labels them), the absolute key beside it.
      const layer = s.layers.find(l => String(l.key) === key);
      const name = layer ? 'layer ' + (layer.offset >= 0 ? '+' : '') + layer.offset + ' (key ' + key + ')' : 'layer ' + key;
      fig.querySelector('figcaption').textContent = name + '  t = ' + fmt(img.t, 2) + ' s  (v' + img.version + ')';
      if (shown.get(key) !== img.version) {
        fig.querySelector('img').src = img.url;
        fig.dataset.version = img.version;
        shown.set(key, img.version);
      }
    }
    document.body.dataset.polls = Number(document.body.dataset.polls) + 1;
    document.getElementById('status').textContent = 'updated ' + new Date().toLocaleTimeString();
  } catch (e) {
    document.getElementById('status').textContent = 'server unreachable: ' + e;
  }
  setTimeout(poll, REFRESH_MS);
}
poll();
</script>
</body></html>
)HTML";

void replaceAll(std::string& s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
    s.replace(p, from.size(), to);
}
}  // namespace

std::string dashboardHtml(const DashboardOptions& options) {
  std::string page = kPage;
  replaceAll(page, "@TITLE@", htmlEscape(options.title));
  replaceAll(page, "@REFRESH@", std::to_string(options.refresh_ms));
  return page;
}

}  // namespace occ4d::dashboard
