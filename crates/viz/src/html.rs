//! A self-contained HTML view of a [`Drawing`]: one file, no network, no CDN. A canvas with an
//! orthographic orbit view (drag to turn, wheel to zoom, shift-drag to pan), the robot animated
//! along the plan (play/pause, a time slider), the legend, and the same colours as the PNG.
//!
//! The page sets `data-status` on `<body>`: `ok` after its first frame, `error: …` if a script
//! error happened (the headless-Chromium test reads it).

use crate::drawing::Drawing;
use crate::raster::Rgb;
use crate::VizError;
use serde_json::{json, Value};
use std::path::Path;

/// Most points written into the page (the rest are left out by a fixed stride).
pub const MAX_POINTS: usize = 60_000;

fn mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// A point's coordinates to the millimetre.
fn xyz(p: &nalgebra::Point3<f64>) -> [f64; 3] {
    [mm(p.x), mm(p.y), mm(p.z)]
}

struct Colors(Vec<Rgb>);

impl Colors {
    fn id(&mut self, c: Rgb) -> usize {
        match self.0.iter().position(|x| *x == c) {
            Some(i) => i,
            None => {
                self.0.push(c);
                self.0.len() - 1
            }
        }
    }
}

/// The page's data, as JSON.
pub fn page_data(d: &Drawing) -> Value {
    let mut colors = Colors(Vec::new());
    let stride = d.points.len().div_ceil(MAX_POINTS).max(1);
    let mut pts = Vec::new();
    let mut pc = Vec::new();
    for (p, c) in d.points.iter().step_by(stride) {
        pts.extend(xyz(p));
        pc.push(colors.id(*c));
    }
    let lines: Vec<Value> = d
        .lines
        .iter()
        .map(|l| {
            let [ax, ay, az] = xyz(&l.a);
            let [bx, by, bz] = xyz(&l.b);
            json!([ax, ay, az, bx, by, bz, colors.id(l.color), l.width])
        })
        .collect();
    // With an animation the page shows the moving robot in place of the PNG's snapshots.
    let snapshots: &[crate::Triangle] = if d.animation.is_some() {
        &[]
    } else {
        &d.triangles
    };
    let tris: Vec<Value> = snapshots
        .iter()
        .map(|t| {
            let mut v: Vec<Value> = t.p.iter().flat_map(xyz).map(Value::from).collect();
            v.push(colors.id(t.color).into());
            Value::Array(v)
        })
        .collect();
    let labels: Vec<Value> = d
        .labels
        .iter()
        .map(|l| {
            let [x, y, z] = xyz(&l.at);
            json!([x, y, z, l.text, colors.id(l.color), l.both_views])
        })
        .collect();
    let legend: Vec<Value> = d
        .legend
        .iter()
        .map(|(c, t)| json!([colors.id(*c), t]))
        .collect();
    let anim = d.animation.as_ref().map(|a| {
        let parts: Vec<Value> = a
            .parts
            .iter()
            .enumerate()
            .map(|(j, (link, tris))| {
                let flat: Vec<f64> = tris.iter().flat_map(|t| t.iter().flat_map(xyz)).collect();
                match a.part_colors.iter().find(|(k, _)| *k == j) {
                    Some((_, c)) => json!({"link": link, "tris": flat, "color": colors.id(*c)}),
                    None => json!({"link": link, "tris": flat}),
                }
            })
            .collect();
        let frames: Vec<Value> = a
            .frames
            .iter()
            .map(|poses| {
                let v: Vec<Value> = a
                    .parts
                    .iter()
                    .map(|(link, _)| {
                        let Some(p) = poses.get(*link) else {
                            return Value::Null;
                        };
                        let [x, y, z] = xyz(&p.translation.vector.into());
                        let q = p.rotation.coords;
                        // x y z, then the quaternion x y z w.
                        json!([
                            x,
                            y,
                            z,
                            (q.x * 1e5).round() / 1e5,
                            (q.y * 1e5).round() / 1e5,
                            (q.z * 1e5).round() / 1e5,
                            (q.w * 1e5).round() / 1e5
                        ])
                    })
                    .collect();
                Value::Array(v)
            })
            .collect();
        let tool: Vec<f64> = a.tool.iter().flat_map(xyz).collect();
        json!({"parts": parts, "frames": frames, "dt": a.dt, "tool": tool})
    });
    let focus = d.focus.map(|(lo, hi)| [xyz(&lo), xyz(&hi)].concat());
    json!({
        "title": d.title,
        "colors": colors.0,
        "points": pts,
        "point_colors": pc,
        "point_stride": stride,
        "lines": lines,
        "tris": tris,
        "labels": labels,
        "legend": legend,
        "focus": focus,
        "camera": d.camera.as_ref().map(xyz),
        "anim": anim,
    })
}

/// The whole page.
pub fn page(d: &Drawing) -> String {
    let data = page_data(d).to_string().replace("</", "<\\/");
    let title = d
        .title
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>{title}</title>\n\
         <style>{CSS}</style></head>\n<body data-status=\"loading\">\n{BODY}\n\
         <script id=\"data\" type=\"application/json\">{data}</script>\n<script>{JS}</script>\n</body></html>\n"
    )
}

/// Writes the page to `path` atomically.
pub fn write_html(d: &Drawing, path: &Path) -> Result<(), VizError> {
    if d.focus.is_none() {
        return Err(VizError::Empty);
    }
    primgrasp_cloud::io::write_atomic(path, page(d).as_bytes())?;
    Ok(())
}

const CSS: &str = "html,body{margin:0;height:100%;font:13px system-ui,sans-serif;background:#fafafa;color:#222}\
#bar{position:absolute;left:0;right:0;top:0;padding:6px 10px;background:rgba(255,255,255,.85);border-bottom:1px solid #ddd}\
#legend{position:absolute;left:0;right:0;bottom:0;padding:4px 10px;background:rgba(255,255,255,.85);border-top:1px solid #ddd}\
#legend span{display:inline-block;margin-right:14px}#legend i{display:inline-block;width:10px;height:10px;margin-right:4px;vertical-align:-1px}\
canvas{display:block;width:100%;height:100%;cursor:grab}#anim{margin-left:16px}#t{vertical-align:middle;width:240px}";

const BODY: &str = "<canvas id=\"c\"></canvas>\n<div id=\"bar\"><b id=\"title\"></b> \
<span style=\"color:#666\">drag: orbit · shift-drag: pan · wheel: zoom · double-click: reset</span> \
<label><input id=\"glabels\" type=\"checkbox\"> grasp labels</label>\
<span id=\"anim\" hidden><button id=\"play\">pause</button> <input id=\"t\" type=\"range\" min=\"0\" value=\"0\"> <span id=\"time\"></span></span></div>\n\
<div id=\"legend\"></div>";

const JS: &str = r##"
"use strict";
window.addEventListener("error", e => { document.body.dataset.status = "error: " + e.message; });
(function () {
  const D = JSON.parse(document.getElementById("data").textContent);
  const cv = document.getElementById("c"), g = cv.getContext("2d");
  const col = i => { const c = D.colors[i]; return "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"; };
  const shade = (i, f) => { const c = D.colors[i]; return "rgb(" + (c[0] * f | 0) + "," + (c[1] * f | 0) + "," + (c[2] * f | 0) + ")"; };
  document.getElementById("title").textContent = D.title;
  const leg = document.getElementById("legend");
  for (const [ci, text] of D.legend) {
    const s = document.createElement("span"), sw = document.createElement("i");
    sw.style.background = col(ci); s.appendChild(sw); s.appendChild(document.createTextNode(text)); leg.appendChild(s);
  }
  const f = D.focus || [-0.5, -0.5, 0, 0.5, 0.5, 0.5];
  const center0 = [(f[0] + f[3]) / 2, (f[1] + f[4]) / 2, (f[2] + f[5]) / 2];
  const extent = Math.max(0.1, Math.hypot(f[3] - f[0], f[4] - f[1], f[5] - f[2]));
  let yaw0 = Math.PI, pitch0 = 0.6;
  if (D.camera) {
    const d = [center0[0] - D.camera[0], center0[1] - D.camera[1], center0[2] - D.camera[2]];
    yaw0 = Math.atan2(d[1], d[0]); pitch0 = Math.max(0.1, Math.min(1.5, Math.atan2(-d[2], Math.hypot(d[0], d[1]))));
  }
  let yaw, pitch, zoom, center;
  const reset = () => { yaw = yaw0; pitch = pitch0; zoom = 1; center = center0.slice(); };
  reset();
  // Robot link poses per frame: quaternion x y z w rotates the link's triangles.
  const A = D.anim;
  let frame = 0, playing = !!A, last = null;
  const rot = (q, p) => {
    const [x, y, z, w] = q, [px, py, pz] = p;
    const ix = w * px + y * pz - z * py, iy = w * py + z * px - x * pz, iz = w * pz + x * py - y * px, iw = -x * px - y * py - z * pz;
    return [ix * w + iw * -x + iy * -z - iz * -y, iy * w + iw * -y + iz * -x - ix * -z, iz * w + iw * -z + ix * -y - iy * -x];
  };
  const slider = document.getElementById("t"), timeLabel = document.getElementById("time");
  if (A && A.frames.length) {
    document.getElementById("anim").hidden = false;
    slider.max = A.frames.length - 1;
    slider.oninput = () => { frame = +slider.value; playing = false; document.getElementById("play").textContent = "play"; draw(); };
    document.getElementById("play").onclick = () => { playing = !playing; document.getElementById("play").textContent = playing ? "pause" : "play"; last = null; };
  }
  function basis() {
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const fw = [cy * cp, sy * cp, -sp];          // into the screen
    const rt = [sy, -cy, 0];                     // right = fw × z
    const up = [rt[1] * fw[2] - rt[2] * fw[1], rt[2] * fw[0] - rt[0] * fw[2], rt[0] * fw[1] - rt[1] * fw[0]];
    return { fw, rt, up };
  }
  function draw() {
    const W = cv.clientWidth, H = cv.clientHeight, dpr = window.devicePixelRatio || 1;
    if (cv.width !== W * dpr || cv.height !== H * dpr) { cv.width = W * dpr; cv.height = H * dpr; }
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#fafafa"; g.fillRect(0, 0, W, H);
    const { fw, rt, up } = basis();
    const s = zoom * 1.3 * Math.min(W, H) / extent;
    const P = (x, y, z) => {
      const dx = x - center[0], dy = y - center[1], dz = z - center[2];
      return [W / 2 + s * (dx * rt[0] + dy * rt[1] + dz * rt[2]), H / 2 - s * (dx * up[0] + dy * up[1] + dz * up[2]), dx * fw[0] + dy * fw[1] + dz * fw[2]];
    };
    const items = [];
    const pts = D.points;
    for (let i = 0, k = 0; i < pts.length; i += 3, k++) { const p = P(pts[i], pts[i + 1], pts[i + 2]); items.push([p[2], 0, p, D.point_colors[k]]); }
    const tri = (a, b, c, ci) => {
      const n = [(b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]), (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2]), (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])];
      const nl = Math.hypot(n[0], n[1], n[2]) || 1, lam = Math.abs(n[0] * fw[0] + n[1] * fw[1] + n[2] * fw[2]) / nl;
      const pa = P(...a), pb = P(...b), pc = P(...c);
      items.push([(pa[2] + pb[2] + pc[2]) / 3, 1, [pa, pb, pc], ci, 0.45 + 0.55 * lam]);
    };
    for (const t of D.tris) tri(t.slice(0, 3), t.slice(3, 6), t.slice(6, 9), t[9]);
    if (A && A.frames.length) {
      const fr = A.frames[Math.min(frame, A.frames.length - 1)];
      A.parts.forEach((part, j) => {
        const pose = fr[j]; if (!pose) return;
        const q = pose.slice(3), tp = pose.slice(0, 3), T = part.tris;
        const tf = i => { const r = rot(q, [T[i], T[i + 1], T[i + 2]]); return [r[0] + tp[0], r[1] + tp[1], r[2] + tp[2]]; };
        const ci = part.color === undefined ? A.robot_color : part.color;
        for (let i = 0; i < T.length; i += 9) tri(tf(i), tf(i + 3), tf(i + 6), ci);
      });
    }
    for (const l of D.lines) { const a = P(l[0], l[1], l[2]), b = P(l[3], l[4], l[5]); items.push([(a[2] + b[2]) / 2 - 0.004, 2, [a, b], l[6], l[7]]); }
    items.sort((x, y) => y[0] - x[0]);
    const ps = Math.max(1.5, Math.min(4, s * 0.004));
    for (const it of items) {
      if (it[1] === 0) { g.fillStyle = col(it[3]); g.fillRect(it[2][0] - ps / 2, it[2][1] - ps / 2, ps, ps); }
      else if (it[1] === 1) {
        const [a, b, c] = it[2]; g.fillStyle = shade(it[3], it[4]);
        g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.lineTo(c[0], c[1]); g.closePath(); g.fill();
      } else { const [a, b] = it[2]; g.strokeStyle = col(it[3]); g.lineWidth = it[4]; g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke(); }
    }
    if (A && A.tool.length) {
      g.strokeStyle = "#1e1e1e"; g.lineWidth = 2; g.beginPath();
      for (let i = 0; i < A.tool.length; i += 3) { const p = P(A.tool[i], A.tool[i + 1], A.tool[i + 2]); if (i) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]); }
      g.stroke();
      timeLabel.textContent = (frame * A.dt).toFixed(2) + " s";
      slider.value = frame;
    }
    g.font = "12px system-ui,sans-serif";
    const showAll = document.getElementById("glabels").checked;
    for (const l of D.labels) { if (!l[5] && !showAll) continue; const p = P(l[0], l[1], l[2]); g.fillStyle = "rgba(255,255,255,.8)"; const w = g.measureText(l[3]).width; g.fillRect(p[0] + 3, p[1] - 13, w + 4, 15); g.fillStyle = col(l[4]); g.fillText(l[3], p[0] + 5, p[1] - 2); }
    if (document.body.dataset.status === "loading") document.body.dataset.status = "ok";
  }
  if (A) {
    // The robot's colour joins the palette.
    A.robot_color = D.colors.length; D.colors.push([120, 130, 175]);
  }
  let drag = null;
  cv.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY, e.shiftKey]; cv.style.cursor = "grabbing"; });
  window.addEventListener("mouseup", () => { drag = null; cv.style.cursor = "grab"; });
  window.addEventListener("mousemove", e => {
    if (!drag) return;
    const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
    if (drag[2]) {
      const { rt, up } = basis(), s = zoom * 1.3 * Math.min(cv.clientWidth, cv.clientHeight) / extent;
      for (let k = 0; k < 3; k++) center[k] -= (dx * rt[k] - dy * up[k]) / s;
    } else { yaw -= dx * 0.01; pitch = Math.max(-1.55, Math.min(1.55, pitch + dy * 0.01)); }
    drag[0] = e.clientX; drag[1] = e.clientY; draw();
  });
  cv.addEventListener("wheel", e => { e.preventDefault(); zoom *= Math.exp(-e.deltaY * 0.001); draw(); }, { passive: false });
  cv.addEventListener("dblclick", () => { reset(); draw(); });
  document.getElementById("glabels").onchange = draw;
  window.addEventListener("resize", draw);
  function tick(ts) {
    if (playing && A && A.frames.length) {
      if (last === null) last = ts;
      const adv = Math.floor((ts - last) / 1000 / A.dt);
      if (adv > 0) { frame = (frame + adv) % A.frames.length; last += adv * A.dt * 1000; }
      draw();
    }
    requestAnimationFrame(tick);
  }
  draw();
  requestAnimationFrame(tick);
})();
"##;
