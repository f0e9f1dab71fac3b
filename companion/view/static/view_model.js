// The live map's model: every message is validated field by field before it is kept, and the
// page's state at any point of the slider is a fold of the kept messages up to that point.
// Anything malformed is counted by reason and dropped; nothing a broker delivers can throw here.
"use strict";

(function (global) {
  const LEAVES = {
    state: "state",
    status: "status",
    target: "target",
    vt: "vt_assignment",
    obstacles: "obstacles",
    events: "event",
  };
  const EVENTS = ["caught", "escaped", "collision", "failsafe", "aborted"];
  const MAX_PAYLOAD_CHARS = 256 * 1024;
  const MAX_OBSTACLE_CELLS = 4096;
  const MAX_TRACK_POINTS = 20000;
  const MAX_SIGHTINGS = 200;

  function isInt(v, lo, hi) {
    return typeof v === "number" && Number.isInteger(v) && v >= lo && v <= hi;
  }
  function isNum(v, lo, hi) {
    return typeof v === "number" && Number.isFinite(v) && v >= lo && v <= hi;
  }
  function isText(v) {
    return typeof v === "string" && v.length >= 1 && v.length <= 64;
  }
  function isObject(v) {
    return v !== null && typeof v === "object" && !Array.isArray(v);
  }

  function Model(mission) {
    this.mission = mission;
    this.prefix = "uavtrack/" + mission.name + "/uav/";
    // a cell may lie a little off the map (a tracker pushed past the fence), never far
    this.margin = 4;
    this.messages = [];
    this.received = 0;
    this.dropped = {};
  }

  Model.prototype.drop = function (reason) {
    this.dropped[reason] = (this.dropped[reason] || 0) + 1;
    return null;
  };

  Model.prototype.cell = function (c, integer) {
    const m = this.margin;
    if (!Array.isArray(c) || c.length !== 2) return false;
    const check = integer ? isInt : isNum;
    return check(c[0], -m, this.mission.width + m) && check(c[1], -m, this.mission.height + m);
  };

  // topic: string; payload: a string (live) or an already parsed value (playback); t: seconds
  Model.prototype.accept = function (topic, payload, t) {
    this.received += 1;
    try {
      const kept = this.validate(topic, payload, t);
      if (kept !== null) this.messages.push(kept);
      return kept;
    } catch (err) {
      return this.drop("exception");
    }
  };

  Model.prototype.validate = function (topic, payload, t) {
    if (typeof topic !== "string" || !topic.startsWith(this.prefix)) return this.drop("topic");
    const parts = topic.slice(this.prefix.length).split("/");
    if (parts.length !== 2 || !/^[1-9][0-9]{0,2}$/.test(parts[0])) return this.drop("topic");
    const sysid = Number(parts[0]);
    const type = Object.prototype.hasOwnProperty.call(LEAVES, parts[1]) ? LEAVES[parts[1]] : null;
    if (sysid > 254 || type === null) return this.drop("topic");
    let p = payload;
    if (typeof p === "string") {
      if (p.length > MAX_PAYLOAD_CHARS) return this.drop("too_long");
      try {
        p = JSON.parse(p);
      } catch (err) {
        return this.drop("not_json");
      }
    }
    if (!isObject(p)) return this.drop("not_object");
    if (p.type !== type) return this.drop("type");
    if (p.sysid !== sysid) return this.drop("sysid");
    if (p.v !== 1) return this.drop("version");
    if (!isInt(p.epoch, 0, Number.MAX_SAFE_INTEGER) || !isInt(p.seq, 0, Number.MAX_SAFE_INTEGER)) {
      return this.drop("envelope");
    }
    if (!isNum(p.t, -1e12, 1e12)) return this.drop("envelope");
    if (!isNum(t, 0, 1e12)) return this.drop("time");
    const msg = this.fields(type, p);
    if (msg === null) return this.drop("field");
    return { t: t, type: type, sysid: sysid, msg: msg };
  };

  // the fields the page uses, copied out of a checked payload (null if one is wrong)
  Model.prototype.fields = function (type, p) {
    switch (type) {
      case "state": {
        const stepOk = p.step === undefined || p.step === null || isInt(p.step, 0, 1e6);
        const hasGoal = p.goal !== undefined && p.goal !== null;
        if (!this.cell(p.position_cells, false) || !stepOk) return null;
        if (hasGoal && !this.cell(p.goal, true)) return null;
        if (!isText(p.role) || !isText(p.planner) || !isText(p.status)) return null;
        return {
          x: p.position_cells[0],
          y: p.position_cells[1],
          role: p.role,
          planner: p.planner,
          status: p.status,
          step: p.step === undefined ? null : p.step,
          goal: hasGoal ? [p.goal[0], p.goal[1]] : null,
        };
      }
      case "status":
        if (p.status !== "online" && p.status !== "offline") return null;
        return { status: p.status };
      case "target":
        if (!this.cell(p.cell, true) || !isInt(p.source_sysid, 1, 254)) return null;
        return { x: p.cell[0], y: p.cell[1], source: p.source_sysid };
      case "vt_assignment": {
        if (!isInt(p.term, 0, 1e9) || !isInt(p.main_sysid, 1, 254) || !isObject(p.targets)) {
          return null;
        }
        const keys = Object.keys(p.targets);
        if (keys.length > 64) return null;
        const slots = {};
        for (const key of keys) {
          if (!/^[1-9][0-9]{0,2}$/.test(key) || Number(key) > 254) return null;
          if (!this.cell(p.targets[key], true)) return null;
          slots[key] = [p.targets[key][0], p.targets[key][1]];
        }
        return { term: p.term, main: p.main_sysid, slots: slots };
      }
      case "obstacles": {
        if (!Array.isArray(p.cells) || p.cells.length > MAX_OBSTACLE_CELLS) return null;
        const cells = [];
        for (const c of p.cells) {
          if (!this.cell(c, true)) return null;
          cells.push([c[0], c[1]]);
        }
        return { cells: cells };
      }
      case "event": {
        if (EVENTS.indexOf(p.event) < 0) return null;
        const d = isObject(p.details) ? p.details : {};
        return {
          event: p.event,
          step: isInt(d.step, 0, 1e6) ? d.step : null,
          by: isInt(d.by, 1, 254) ? d.by : null,
        };
      }
      default:
        return null;
    }
  };

  function emptyState() {
    return {
      trackers: {},
      target: null,
      sightings: [],
      vt: null,
      obstacles: new Map(),
      events: [],
      step: 0,
    };
  }

  function apply(s, m) {
    const tr = s.trackers[m.sysid] || (s.trackers[m.sysid] = {
      sysid: m.sysid, x: null, y: null, role: "", planner: "", status: "", step: null,
      online: true, track: [],
    });
    switch (m.type) {
      case "state": {
        const v = m.msg;
        tr.x = v.x;
        tr.y = v.y;
        tr.role = v.role;
        tr.planner = v.planner;
        tr.status = v.status;
        tr.goal = v.goal;
        tr.online = true;
        if (v.step !== null) {
          tr.step = v.step;
          s.step = Math.max(s.step, v.step);
        }
        if (tr.track.length < MAX_TRACK_POINTS) tr.track.push([v.x, v.y]);
        break;
      }
      case "status":
        tr.online = m.msg.status === "online";
        break;
      case "target":
        s.target = { x: m.msg.x, y: m.msg.y, by: m.sysid, t: m.t };
        s.sightings.push([m.msg.x, m.msg.y, m.sysid]);
        if (s.sightings.length > MAX_SIGHTINGS) s.sightings.shift();
        break;
      case "vt_assignment":
        s.vt = m.msg;
        break;
      case "obstacles":
        for (const c of m.msg.cells) s.obstacles.set(c[0] + "," + c[1], c);
        break;
      case "event":
        s.events.push({ sysid: m.sysid, event: m.msg.event, step: m.msg.step, by: m.msg.by });
        break;
      default:
        break;
    }
  }

  // the state after the first n kept messages; `cache` makes the live case (n growing) O(new)
  Model.prototype.stateAt = function (n, cache) {
    let s = cache && cache.n <= n ? cache.state : emptyState();
    let i = cache && cache.n <= n ? cache.n : 0;
    for (; i < n && i < this.messages.length; i += 1) apply(s, this.messages[i]);
    return { n: i, state: s };
  };

  // what a tracker flies to: the goal its state message names, else (an older sender) its
  // virtual-target slot, else the target
  function goalOf(s, tr) {
    if (tr.goal) return tr.goal;
    const slot = s.vt && s.vt.slots[String(tr.sysid)];
    if (slot) return slot;
    return s.target ? [s.target.x, s.target.y] : null;
  }

  global.UavViewModel = { Model: Model, goalOf: goalOf, emptyState: emptyState };
})(typeof window !== "undefined" ? window : globalThis);
