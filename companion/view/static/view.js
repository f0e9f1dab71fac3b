// The live map page: reads /config.json and /mission.json, then either subscribes to the fleet
// over MQTT-over-WebSocket (read-only viewer login) or replays /traffic.json, and draws the state
// at the slider's position. window.uavtrackView.state() exposes what is drawn, for tests.
"use strict";

(function () {
  const COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"];
  const AREA_FILL = { open: "#f3f8ef", known: "#eaf0f8", unknown: "#f7f0e4" };
  const page = {
    mode: "loading",
    connected: false,
    model: null,
    mission: null,
    cursor: 0,
    follow: true,
    cache: null,
    error: null,
    known: new Set(),
  };

  function el(id) {
    return document.getElementById(id);
  }

  function colour(sysid) {
    return COLOURS[sysid % COLOURS.length];
  }

  async function getJson(path) {
    const response = await fetch(path, { cache: "no-store" });
    if (!response.ok) throw new Error(path + ": HTTP " + response.status);
    return response.json();
  }

  function current() {
    const model = page.model;
    const total = model.messages.length;
    const n = page.follow ? total : Math.min(page.cursor, total);
    const cached = page.cache && page.cache.n <= n ? page.cache : null;
    page.cache = model.stateAt(n, cached);
    return { n: n, total: total, s: page.cache.state };
  }

  function geometry(canvas, mission) {
    const px = Math.max(2, Math.floor(Math.min(900 / mission.width, 600 / mission.height)));
    canvas.width = mission.width * px;
    canvas.height = mission.height * px;
    return px;
  }

  function draw() {
    if (!page.model) return;
    const { n, total, s } = current();
    const mission = page.mission;
    const canvas = el("map");
    const ctx = canvas.getContext("2d");
    const px = page.px;
    const H = mission.height;
    const X = (x) => x * px;
    const Y = (y) => (H - y) * px;
    const centre = (c) => [X(c[0] + 0.5), Y(c[1] + 0.5)];
    mission.area_kinds.forEach(function (kind, x) {
      ctx.fillStyle = AREA_FILL[kind] || "#ffffff";
      ctx.fillRect(X(x), 0, px, canvas.height);
    });
    ctx.fillStyle = "#4d4d4d";
    for (const run of mission.known_obstacles) {
      ctx.fillRect(X(run[1]), Y(run[0] + 1), (run[2] - run[1] + 1) * px, px);
    }
    ctx.fillStyle = "#c0504d";
    for (const [key, c] of s.obstacles) {
      // trackers report the known cells they sense too: those stay drawn as known
      if (!page.known.has(key)) ctx.fillRect(X(c[0]), Y(c[1] + 1), px, px);
    }
    ctx.fillStyle = "rgba(214, 39, 40, 0.25)";
    for (const c of s.sightings) {
      const [cx, cy] = centre(c);
      ctx.fillRect(cx - px / 4, cy - px / 4, px / 2, px / 2);
    }
    if (s.vt) {
      for (const key of Object.keys(s.vt.slots)) {
        const [cx, cy] = centre(s.vt.slots[key]);
        ctx.strokeStyle = colour(Number(key));
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.moveTo(cx, cy - px);
        ctx.lineTo(cx + px, cy);
        ctx.lineTo(cx, cy + px);
        ctx.lineTo(cx - px, cy);
        ctx.closePath();
        ctx.stroke();
      }
    }
    if (s.target) {
      const [cx, cy] = centre([s.target.x, s.target.y]);
      ctx.strokeStyle = "rgba(214, 39, 40, 0.6)";
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.arc(cx, cy, mission.capture_radius_cells * px, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.fillStyle = "#d62728";
      ctx.beginPath();
      ctx.arc(cx, cy, Math.max(3, px * 0.6), 0, 2 * Math.PI);
      ctx.fill();
    }
    for (const tr of Object.values(s.trackers)) {
      if (tr.x === null) continue;
      ctx.strokeStyle = colour(tr.sysid);
      ctx.lineWidth = 2;
      ctx.beginPath();
      tr.track.forEach(function (p, i) {
        const [cx, cy] = [X(p[0]), Y(p[1])];
        if (i === 0) ctx.moveTo(cx, cy);
        else ctx.lineTo(cx, cy);
      });
      ctx.stroke();
      const goal = UavViewModel.goalOf(s, tr);
      if (goal) {
        const [gx, gy] = centre(goal);
        ctx.setLineDash([4, 4]);
        ctx.lineWidth = 1;
        ctx.beginPath();
        ctx.moveTo(X(tr.x), Y(tr.y));
        ctx.lineTo(gx, gy);
        ctx.stroke();
        ctx.setLineDash([]);
      }
      ctx.fillStyle = tr.online ? colour(tr.sysid) : "#999999";
      ctx.beginPath();
      ctx.arc(X(tr.x), Y(tr.y), Math.max(4, px * 0.7), 0, 2 * Math.PI);
      ctx.fill();
      ctx.fillStyle = "#000000";
      ctx.font = "12px sans-serif";
      ctx.fillText(String(tr.sysid), X(tr.x) + px, Y(tr.y) - px);
    }
    panel(s, n, total);
  }

  function panel(s, n, total) {
    const rows = Object.values(s.trackers)
      .map(function (tr) {
        const cells = [tr.sysid, tr.role, tr.planner, tr.step === null ? "" : tr.step, tr.status,
          tr.online ? "online" : "offline"];
        return '<tr data-sysid="' + tr.sysid + '" style="color:' + colour(tr.sysid) + '">' +
          cells.map((c) => "<td>" + escapeHtml(String(c)) + "</td>").join("") + "</tr>";
      })
      .join("");
    setHtml("trackers", rows);
    setHtml("events", s.events
      .map(function (e) {
        const by = e.by === null ? "" : " by UAV " + e.by;
        const at = e.step === null ? "" : " at step " + e.step;
        return '<li data-event="' + escapeHtml(e.event) + '">UAV ' + e.sysid + ": " +
          escapeHtml(e.event) + by + at + "</li>";
      })
      .join(""));
    const dropped = Object.values(page.model.dropped).reduce((a, b) => a + b, 0);
    el("status").textContent = page.mode + (page.mode === "live" ?
      (page.connected ? " (connected)" : " (connecting)") : "") + " · step " + s.step +
      " · messages " + n + "/" + total + " · dropped " + dropped +
      (page.error ? " · " + page.error : "");
    const slider = el("slider");
    slider.max = String(total);
    slider.value = String(n);
  }

  // the panel is redrawn with the map: replace its HTML only when it changed
  function setHtml(id, html) {
    const node = el(id);
    if (node.dataset.html !== html) {
      node.innerHTML = html;
      node.dataset.html = html;
    }
  }

  function escapeHtml(text) {
    return text.replace(/[&<>"']/g, (c) => "&#" + c.charCodeAt(0) + ";");
  }

  function state() {
    if (!page.model) return { mode: page.mode, trackers: [], target: null, roles: {}, step: 0 };
    const { n, total, s } = current();
    const trackers = Object.values(s.trackers).map(function (tr) {
      return {
        sysid: tr.sysid, x: tr.x, y: tr.y, role: tr.role, planner: tr.planner,
        status: tr.status, step: tr.step, online: tr.online, track_points: tr.track.length,
        goal: UavViewModel.goalOf(s, tr),
      };
    });
    const roles = {};
    for (const tr of trackers) roles[tr.sysid] = tr.role;
    return {
      mode: page.mode,
      connected: page.connected,
      error: page.error,
      received: page.model.received,
      kept: total,
      dropped: Object.assign({}, page.model.dropped),
      cursor: n,
      step: s.step,
      trackers: trackers,
      roles: roles,
      target: s.target,
      sightings: s.sightings.length,
      vt: s.vt,
      discovered_obstacles: s.obstacles.size,
      events: s.events.slice(),
      captures: s.events.filter((e) => e.event === "caught"),
    };
  }

  function seek(n) {
    page.follow = n >= page.model.messages.length;
    page.cursor = n;
    draw();
  }

  function live(config) {
    page.mode = "live";
    if (!config.ws_url) {
      page.error = "no broker WebSocket URL";
      return;
    }
    const client = mqtt.connect(config.ws_url, {
      protocolVersion: 4,
      username: config.username || undefined,
      password: config.password || undefined,
      clean: true,
      reconnectPeriod: 1000,
      clientId: "uavtrack-view-" + Math.random().toString(16).slice(2, 10),
    });
    const decoder = new TextDecoder("utf-8");
    client.on("connect", function () {
      page.connected = true;
      page.error = null;
      client.subscribe(page.model.prefix + "+/+", { qos: 0 });
    });
    client.on("close", function () {
      page.connected = false;
    });
    client.on("error", function (err) {
      page.error = String(err && err.message ? err.message : err).slice(0, 120);
    });
    client.on("message", function (topic, payload) {
      let text = null;
      try {
        text = decoder.decode(payload);
      } catch (err) {
        text = null;
      }
      page.model.accept(topic, text, Date.now() / 1000);
    });
  }

  function playback(traffic) {
    page.mode = "playback";
    const messages = traffic && Array.isArray(traffic.messages) ? traffic.messages : [];
    for (const m of messages) {
      if (m && typeof m === "object") page.model.accept(m.topic, m.payload, m.t);
    }
  }

  let playing = null;
  function togglePlay() {
    if (playing !== null) {
      clearInterval(playing);
      playing = null;
      return;
    }
    if (page.follow || page.cursor >= page.model.messages.length) seek(0);
    playing = setInterval(function () {
      const next = Math.min(page.model.messages.length, page.cursor + 5);
      seek(next);
      if (next >= page.model.messages.length) togglePlay();
    }, 50);
  }

  async function start() {
    try {
      const [config, mission] = await Promise.all([getJson("config.json"), getJson("mission.json")]);
      page.mission = mission;
      page.known = new Set();
      for (const run of mission.known_obstacles) {
        for (let x = run[1]; x <= run[2]; x += 1) page.known.add(x + "," + run[0]);
      }
      page.model = new UavViewModel.Model(mission);
      page.px = geometry(el("map"), mission);
      el("title").textContent = "uavtrack · " + mission.name;
      if (config.mode === "playback") playback(await getJson("traffic.json"));
      else live(config);
    } catch (err) {
      page.error = String(err);
      el("status").textContent = "error: " + page.error;
      return;
    }
    el("slider").addEventListener("input", function (ev) {
      seek(Number(ev.target.value));
    });
    el("play").addEventListener("click", togglePlay);
    setInterval(draw, 200);
    draw();
  }

  window.uavtrackView = { state: state, seek: seek };
  start();
})();
