/* exo_gym results site: tables, filters and the trace viewer.
 * Data: window.EXO_SITE (data/results.js), window.EXO_TRACES (data/traces/<ground>/<key>.js,
 * loaded on demand with a script element, so the page works from file:// too).
 * Plots: plotly.js, bundled in assets/. Written by exo-gym site (exo_gym/benchmark/site.py). */
(function () {
  "use strict";
  var S = window.EXO_SITE;
  var METRIC = {};
  S.metrics.forEach(function (m) { METRIC[m.name] = m; });
  var state = {
    ground: 0, scenario: S.overall, group: "headline", families: {}, oracles: true,
    sort: {key: null, dir: 1}, walkedSort: {key: null, dir: 1}
  };
  var traceCache = {};

  function $(id) { return document.getElementById(id); }
  function el(tag, attrs, children) {
    var e = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) {
      if (k === "text") e.textContent = attrs[k];
      else if (k === "html") e.innerHTML = attrs[k];
      else if (k === "cls") e.className = attrs[k];
      else e.setAttribute(k, attrs[k]);
    });
    (children || []).forEach(function (c) { if (c) e.appendChild(c); });
    return e;
  }
  function esc(s) {
    return String(s).replace(/[&<>"]/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\"": "&quot;"}[c];
    });
  }
  function inline(s) {  // the markdown inline markup of claims files: `code`, **bold**
    return esc(s).replace(/`([^`]+)`/g, "<code>$1</code>").replace(/\*\*([^*]+)\*\*/g, "<b>$1</b>");
  }
  function breakable(name) { return esc(name).replace(/([_\/:])/g, "$1<wbr>"); }
  function breakPath(name) { return esc(name).replace(/([\/:])/g, "$1<wbr>").replace(/\[/g, "<wbr>["); }
  function fmt(x) {
    if (x === null || x === undefined || !isFinite(x)) return "\u2013";
    var a = Math.abs(x);
    if (a < 1e-9) return "0";
    if (a >= 0.01 && a < 1e4) return a < 100 ? String(Number(x.toPrecision(3))) : String(Math.round(x));
    return x.toExponential(2).replace("e+", "e");
  }
  function unitText(u) {
    if (u === "1") return "fraction";
    if (u === "0/1") return "share of episodes";
    return u || "";
  }
  function ground() { return S.grounds[state.ground]; }
  function policyOf(label) {
    var ps = ground().policies;
    for (var i = 0; i < ps.length; i++) if (ps[i].label === label) return ps[i];
    return null;
  }
  function shown(p) { return state.families[p.family] !== false && (state.oracles || !p.oracle); }
  function name(p) { return p.label + (p.oracle ? S.dagger : ""); }

  /* ---------- shared: sortable rows ---------- */
  function compareRows(a, b, key, dir, value) {
    var va = value(a, key), vb = value(b, key);
    var na = va === null || va === undefined || (typeof va === "number" && !isFinite(va));
    var nb = vb === null || vb === undefined || (typeof vb === "number" && !isFinite(vb));
    if (na || nb) return na === nb ? a._i - b._i : (na ? 1 : -1);  // undefined values last
    if (typeof va === "string") return dir * va.localeCompare(vb) || a._i - b._i;
    return dir * (va - vb) || a._i - b._i;
  }
  function headerCell(label, unit, key, sort, best, title) {
    var th = el("th", {scope: "col", "data-key": key, tabindex: "0", title: title || ""});
    th.innerHTML = "<span class=\"h\">" + label + "</span>" +
      (unit ? "<span class=\"unit\">" + esc(unit) + "</span>" : "") +
      (best ? "<span class=\"best\">" + (best === "lower" ? "lower is better \u2193" : "higher is better \u2191") + "</span>" : "");
    if (sort.key === key) {
      th.setAttribute("aria-sort", sort.dir > 0 ? "ascending" : "descending");
      th.classList.add("sorted");
    }
    return th;
  }
  function onSort(table, sort, best, redraw) {
    function go(th) {
      var key = th.getAttribute("data-key");
      if (!key) return;
      if (sort.key === key) sort.dir = -sort.dir;
      else { sort.key = key; sort.dir = (best(key) === "higher") ? -1 : 1; }
      redraw();
    }
    table.onclick = function (ev) { var th = ev.target.closest("th[data-key]"); if (th) go(th); };
    table.onkeydown = function (ev) {
      var th = ev.target.closest("th[data-key]");
      if (th && (ev.key === "Enter" || ev.key === " ")) { ev.preventDefault(); go(th); }
    };
  }

  /* ---------- leaderboard ---------- */
  function groupMetrics() {
    if (state.group === "all") return S.metrics.map(function (m) { return m.name; });
    return S.groups[state.group] || [];
  }
  function cellOf(label, metric) {
    var sc = ground().summary[state.scenario] || {};
    return (sc[label] || {})[metric] || null;
  }
  function leaderboard() {
    var g = ground(), metrics = groupMetrics(), table = $("lb-table");
    var ranks = (g.mean_rank || {})[state.scenario] || {};
    var rows = g.policies.filter(shown).map(function (p, i) {
      return {p: p, _i: g.policies.indexOf(p), rank: ranks[p.label]};
    });
    function value(r, key) {
      if (key === "policy") return r.p.label;
      if (key === "mean_rank") return r.rank;
      if (key === "failed") return r.p.failed;
      var c = cellOf(r.p.label, key);
      return c ? c[0] : null;
    }
    if (state.sort.key) rows.sort(function (a, b) { return compareRows(a, b, state.sort.key, state.sort.dir, value); });
    table.innerHTML = "";
    var head = el("tr");
    head.appendChild(headerCell("policy", "", "policy", state.sort, null, "sort by name"));
    head.appendChild(el("th", {scope: "col", text: "family"}));
    head.appendChild(headerCell("mean rank", "1 = best", "mean_rank", state.sort, "lower",
      "mean of the ranks over the headline metrics every ranked policy has"));
    head.appendChild(headerCell("failed", "episodes", "failed", state.sort, "lower",
      "episodes that diverged or whose policy raised"));
    metrics.forEach(function (m) {
      var d = METRIC[m];
      head.appendChild(headerCell(breakable(m), unitText(d.unit), m, state.sort, d.direction, d.definition));
    });
    table.appendChild(el("thead", {}, [head]));
    var body = el("tbody");
    rows.forEach(function (r) {
      var p = r.p, tr = el("tr", {cls: p.oracle ? "oracle" : "", "data-label": p.label});
      var th = el("th", {scope: "row", cls: "pol", title: p.parameters || p.policy, html: breakPath(name(p))});
      var ep = tracedEpisode(p.label);
      if (ep) {
        var a = el("a", {href: "#traces", cls: "tr-link", title: "show the trace of " + p.label + ", " + ep.scenario + ", seed " + ep.seed, text: "trace"});
        a.onclick = function () { showTrace(ep); };
        th.appendChild(a);
      }
      tr.appendChild(th);
      tr.appendChild(el("td", {cls: "fam", text: p.family}));
      tr.appendChild(el("td", {"data-value": r.rank === null || r.rank === undefined ? "" : r.rank,
        text: p.oracle ? "not ranked" : fmt(r.rank)}));
      tr.appendChild(el("td", {"data-value": p.failed === null ? "" : p.failed,
        text: p.failed === null ? "\u2013" : p.failed + "/" + p.episodes}));
      metrics.forEach(function (m) { tr.appendChild(metricCell(p.label, m)); });
      body.appendChild(tr);
    });
    table.appendChild(body);
    if (!rows.length) body.appendChild(el("tr", {}, [el("td", {colspan: String(4 + metrics.length), text: "No policy matches the filters."})]));
    var scen = state.scenario === S.overall ? "all scenarios pooled" : "scenario " + state.scenario;
    $("lb-ground").textContent = g.env_id + (g.suite ? ", suite " + g.suite : "") + ", " + scen;
  }
  function metricCell(label, m) {
    var c = cellOf(label, m), td = el("td", {"data-value": c && c[0] !== null ? c[0] : "", "data-metric": m});
    if (!c || c[0] === null) {
      var fell = cellOf(label, "fell");
      var never = m === "time_to_fall_s" && fell && fell[0] === 0 && fell[4] > 0;
      td.textContent = never ? "never fell" : "\u2013";
      if (!never) td.title = "undefined (e.g. no fault, no estimator)";
      return td;
    }
    td.innerHTML = "<span class=\"m\">" + fmt(c[0]) + "</span>" +
      (c[3] !== null ? "<span class=\"rk" + (c[3] === 1 ? " first" : "") + "\" title=\"rank\">" + c[3] + "</span>" : "") +
      "<span class=\"ci\">[" + fmt(c[1]) + ", " + fmt(c[2]) + "]</span>";
    td.title = m + ": mean " + c[0] + " " + METRIC[m].unit + ", 95 % interval [" + c[1] + ", " + c[2] + "], n = " + c[4];
    return td;
  }
  function leaderboardControls() {
    var g = ground(), sel = $("lb-scenario");
    sel.innerHTML = "";
    [S.overall].concat(g.scenarios).forEach(function (s) {
      sel.appendChild(el("option", {value: s, text: s === S.overall ? "overall (all scenarios pooled)" : s}));
    });
    if (g.scenarios.indexOf(state.scenario) < 0) state.scenario = S.overall;
    sel.value = state.scenario;
    sel.onchange = function () { state.scenario = sel.value; leaderboard(); };
    var grp = $("lb-group");
    if (!grp.options.length) {
      Object.keys(S.groups).concat(["all"]).forEach(function (k) {
        if (k === "all" || S.groups[k].length) grp.appendChild(el("option", {value: k, text: k === "headline" ? "headline metrics" : k}));
      });
      grp.onchange = function () { state.group = grp.value; leaderboard(); };
    }
    grp.value = state.group;
    $("lb-note").innerHTML = "Each cell: the mean over seeds, its 95 % bootstrap interval " +
      "[low, high] and, in the box, the rank among non-oracle policies (1 = best). Click a " +
      "column header to sort by it (best first; click again to reverse). " + S.dagger +
      ": oracle, reads the true fault from the simulator; a bound on what perfect fault " +
      "knowledge buys, not ranked. \u2013: undefined (no fault, no estimator). Units under each header.";
  }

  /* ---------- time walked ---------- */
  function walked() {
    var g = ground(), w = g.walked, table = $("walked-table");
    table.innerHTML = "";
    if (!w.scenarios.length) {
      $("walked-note").textContent = "No stored episodes for this result set: the time walked needs its episodes.jsonl.";
      return;
    }
    var rows = g.policies.filter(shown).map(function (p) { return {p: p, _i: g.policies.indexOf(p)}; });
    function value(r, key) {
      if (key === "policy") return r.p.label;
      var c = (w.cells[r.p.label] || {})[key];
      return c ? c.mean : null;
    }
    if (state.walkedSort.key) rows.sort(function (a, b) { return compareRows(a, b, state.walkedSort.key, state.walkedSort.dir, value); });
    var head = el("tr");
    head.appendChild(headerCell("policy", "", "policy", state.walkedSort, null));
    w.scenarios.forEach(function (s) {
      var len = w.length_s[s];
      head.appendChild(headerCell(breakable(s), "s" + (len !== null && len !== undefined ? " (of " + fmt(len) + ")" : ""), s, state.walkedSort, "higher"));
    });
    table.appendChild(el("thead", {}, [head]));
    var body = el("tbody");
    rows.forEach(function (r) {
      var tr = el("tr", {cls: r.p.oracle ? "oracle" : ""});
      tr.appendChild(el("th", {scope: "row", cls: "pol", html: breakPath(name(r.p))}));
      w.scenarios.forEach(function (s) {
        var c = (w.cells[r.p.label] || {})[s];
        var td = el("td", {"data-value": c ? c.mean : ""});
        if (!c) td.textContent = "\u2013";
        else {
          var extra = c.fell ? c.fell + "/" + c.n + " fell" + (c.failed ? ", " + c.failed + " failed" : "") +
            (c.max - c.min >= 0.05 ? ", " + fmt(c.min) + "\u2013" + fmt(c.max) + " s" : "") : "0/" + c.n + " fell";
          td.innerHTML = "<span class=\"m\">" + fmt(c.mean) + "</span><span class=\"ci" + (c.fell ? " fellnote" : "") + "\">" + esc(extra) + "</span>";
        }
        tr.appendChild(td);
      });
      body.appendChild(tr);
    });
    table.appendChild(body);
    $("walked-note").textContent = "Time walked (s): per policy and scenario, the mean over seeds of the time of the fall, " +
      "or the episode's length (under each header) without one; k/n fell: seeds that fell, with the range of the " +
      "times when they differ; failed: of those, episodes that diverged or whose policy raised. Click a header to sort.";
  }

  /* ---------- claims ---------- */
  function genericTable(columns, rows) {
    var sort = {key: null, dir: 1}, table = el("table", {cls: "results plain"});
    var data = rows.map(function (r, i) { var o = {_i: i, r: r}; return o; });
    function value(o, key) {
      var v = o.r[Number(key)];
      if (typeof v === "number") return v;
      var n = parseFloat(String(v).replace(/[`*]/g, ""));
      return isNaN(n) || !/^[-+\d.`*]/.test(String(v)) ? String(v) : n;
    }
    function draw() {
      if (sort.key !== null) data.sort(function (a, b) { return compareRows(a, b, sort.key, sort.dir, value); });
      table.innerHTML = "";
      var head = el("tr");
      columns.forEach(function (c, i) { head.appendChild(headerCell(inline(c), "", String(i), sort, null)); });
      table.appendChild(el("thead", {}, [head]));
      var body = el("tbody");
      data.forEach(function (o) {
        var tr = el("tr");
        o.r.forEach(function (v) { tr.appendChild(el("td", {html: typeof v === "number" ? fmt(v) : inline(v)})); });
        body.appendChild(tr);
      });
      table.appendChild(body);
    }
    onSort(table, sort, function () { return "lower"; }, draw);
    draw();
    return el("div", {cls: "table-wrap"}, [table]);
  }
  function claims() {
    var box = $("claims-body"), cs = ground().claims;
    box.innerHTML = "";
    if (!cs.length) {
      box.appendChild(el("p", {cls: "note", html: "No claims table in <code>" + esc(ground().dir) +
        "/</code> yet (<code>exo-gym claims</code> writes <code>claims.md</code>); the page shows it once it is there."}));
      return;
    }
    cs.forEach(function (c) {
      box.appendChild(el("p", {cls: "note", html: "From <code>" + esc(ground().dir + "/" + c.source) + "</code>."}));
      if (c.columns) { box.appendChild(genericTable(c.columns, c.rows)); return; }
      var list = null;
      c.blocks.forEach(function (b) {
        if (b.type !== "item") list = null;
        if (b.type === "heading") box.appendChild(el("h" + Math.min(6, b.level + 2), {html: inline(b.text)}));
        else if (b.type === "paragraph") box.appendChild(el("p", {html: inline(b.text)}));
        else if (b.type === "table") box.appendChild(genericTable(b.columns, b.rows));
        else if (b.type === "item") {
          if (!list) { list = el("ul"); box.appendChild(list); }
          list.appendChild(el("li", {html: inline(b.text)}));
        }
      });
    });
  }

  /* ---------- provenance, metrics ---------- */
  function provenance() {
    var box = $("provenance-body");
    box.innerHTML = "";
    S.grounds.forEach(function (g) {
      var card = el("div", {cls: "card"});
      card.appendChild(el("h3", {text: g.env_id + (g.suite ? ", suite " + g.suite : "")}));
      card.appendChild(el("p", {html: "Result set <code>" + esc(g.dir) + "/</code>: " + g.n_episodes +
        " stored episodes of its leaderboard (tables: <code>leaderboard.md</code>, <code>leaderboard.csv</code>)."}));
      var pv = g.provenance, dl = el("dl");
      if (pv.command) card.appendChild(el("pre", {text: pv.command}));
      else card.appendChild(el("p", {cls: "note", text: "No provenance.json in this result set (exo-gym leaderboard writes it)."}));
      var params = [];
      Object.keys(pv).forEach(function (k) {
        if (k === "command") return;
        if (k.indexOf("parameters of ") === 0) { params.push(k); return; }
        dl.appendChild(el("dt", {text: k}));
        dl.appendChild(el("dd", {text: pv[k]}));
      });
      card.appendChild(dl);
      if (params.length) {
        var det = el("details", {}, [el("summary", {text: "Parameters of each policy (" + params.length + ")"})]);
        var pl = el("dl");
        params.forEach(function (k) {
          pl.appendChild(el("dt", {text: k.slice(14)}));
          pl.appendChild(el("dd", {text: pv[k]}));
        });
        det.appendChild(pl);
        card.appendChild(det);
      }
      box.appendChild(card);
    });
    var site = el("div", {cls: "card"});
    site.appendChild(el("h3", {text: "This page"}));
    site.appendChild(el("pre", {text: S.site.command}));
    site.appendChild(el("p", {text: "exo_gym " + S.site.exo_gym + "; plotly.js " + S.site.plotly_js +
      " (bundled, no network); traces downsampled to at most " + S.site.points + " points per series."}));
    box.appendChild(site);
  }
  function metricsTable() {
    var t = $("metrics-table");
    t.innerHTML = "<thead><tr><th>metric</th><th>unit</th><th>better</th><th>definition</th></tr></thead>";
    var body = el("tbody");
    S.metrics.forEach(function (m) {
      body.appendChild(el("tr", {}, [el("td", {html: "<code>" + breakable(m.name) + "</code>"}),
        el("td", {text: m.unit}), el("td", {text: m.direction}), el("td", {text: m.definition})]));
    });
    t.appendChild(body);
  }

  /* ---------- filters and grounds ---------- */
  function filters() {
    var box = $("filters"), present = {};
    ground().policies.forEach(function (p) { present[p.family] = (present[p.family] || 0) + 1; });
    box.innerHTML = "<span class=\"lbl\">Policies:</span>";
    S.families.forEach(function (f) {
      if (!present[f]) return;
      var cb = el("input", {type: "checkbox", "data-family": f});
      cb.checked = state.families[f] !== false;
      cb.onchange = function () { state.families[f] = cb.checked; redrawTables(); };
      box.appendChild(el("label", {}, [cb, document.createTextNode(" " + f + " (" + present[f] + ")")]));
    });
    var oc = el("input", {type: "checkbox", id: "show-oracles"});
    oc.checked = state.oracles;
    oc.onchange = function () { state.oracles = oc.checked; redrawTables(); };
    box.appendChild(el("label", {}, [oc, document.createTextNode(" oracles " + S.dagger)]));
  }
  function redrawTables() { leaderboard(); walked(); }
  function groundTabs() {
    var nav = $("ground-tabs");
    nav.innerHTML = "";
    S.grounds.forEach(function (g, i) {
      var b = el("button", {type: "button", "data-ground": g.id, "aria-pressed": String(i === state.ground),
        title: g.dir + "/", text: g.env_id + (g.suite ? " \u00b7 suite " + g.suite : "")});
      b.onclick = function () { state.ground = i; showGround(); };
      nav.appendChild(b);
    });
  }
  function showGround() {
    groundTabs(); filters(); leaderboardControls(); redrawTables(); claims(); traceControls();
  }

  /* ---------- traces ---------- */
  function tracedEpisode(label) {  // this scenario's traced episode of a policy, else its first
    var eps = ground().episodes.filter(function (e) { return e.label === label; });
    return eps.filter(function (e) { return e.scenario === state.scenario; })[0] || eps[0] || null;
  }
  function showTrace(ep) {
    $("tr-scenario").value = ep.scenario;
    $("tr-scenario").onchange();
    $("tr-policy").value = ep.label;
    $("tr-policy").onchange();
    $("tr-seed").value = String(ep.seed);
    $("tr-seed").onchange();
  }
  function loadTrace(ep) {
    var id = ground().id + "/" + ep.key;
    if (!traceCache[id]) {
      traceCache[id] = new Promise(function (resolve, reject) {
        var have = (window.EXO_TRACES || {})[id];
        if (have) { resolve(have); return; }
        var s = document.createElement("script");
        s.src = ep.src;
        s.onload = function () { var t = (window.EXO_TRACES || {})[id]; if (t) resolve(t); else reject(new Error("no data in " + ep.src)); };
        s.onerror = function () { delete traceCache[id]; reject(new Error("cannot load " + ep.src)); };
        document.head.appendChild(s);
      }).then(decodeTrace);
    }
    return traceCache[id];
  }
  function decodeTrace(t) {
    if (t._decoded) return Promise.resolve(t._decoded);
    var bin = atob(t.data), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Response(stream).arrayBuffer().then(function (buf) {
      var view = new DataView(buf), out = {}, n = t.n;
      t.series.forEach(function (s, k) {  // [name, offset, scale]; q = -32768 is NaN
        var y = new Array(n), acc = 0;
        for (var j = 0; j < n; j++) {
          acc = ((acc + view.getInt16(2 * (k * n + j), true)) << 16) >> 16;
          y[j] = acc === -32768 ? null : s[1] + s[2] * acc;
        }
        out[s[0]] = y;
      });
      S.joints.forEach(function (j) {  // the true angle: the reference plus the error
        var r = out["q_ref." + j], e = out["err." + j];
        if (r && e) out["q_true." + j] = r.map(function (v, i) { return v === null || e[i] === null ? null : v + e[i]; });
      });
      t._decoded = {series: out, detected: t.detected || null, active: t.active || null, n_samples: t.n_samples};
      return t._decoded;
    });
  }
  function fill(sel, values, labels, keep) {
    sel.innerHTML = "";
    values.forEach(function (v, i) { sel.appendChild(el("option", {value: String(v), text: labels ? labels[i] : String(v)})); });
    if (values.map(String).indexOf(String(keep)) >= 0) sel.value = String(keep);
  }
  function uniq(a) { return a.filter(function (v, i) { return a.indexOf(v) === i; }); }
  function traceControls() {
    var g = ground(), eps = g.episodes, note = $("trace-note"), plots = $("trace-plots");
    var controls = $("trace-controls");
    if (!eps.length) {
      controls.style.display = "none";
      plots.style.display = "none";
      plots.removeAttribute("data-episode");
      note.innerHTML = "This result set has no traces: its store (<code>" + esc(g.dir) + "/traces/</code>) holds none" +
        (g.traces_missing ? " of the " + g.traces_missing + " its episodes name (traces are not committed; " +
          "rerun the leaderboard, which traces the first seed, then <code>exo-gym site</code>)" : "") + ".";
      return;
    }
    controls.style.display = "";
    plots.style.display = "";
    var sSel = $("tr-scenario"), pSel = $("tr-policy"), seedSel = $("tr-seed"), jSel = $("tr-joint");
    var order = g.policies.map(function (p) { return p.label; });
    function episodes(s, l) { return eps.filter(function (e) { return (!s || e.scenario === s) && (!l || e.label === l); }); }
    function refill(level) {
      if (level <= 0) fill(sSel, uniq(eps.map(function (e) { return e.scenario; })).sort(), null, sSel.value);
      if (level <= 1) {
        var labels = uniq(episodes(sSel.value).map(function (e) { return e.label; }));
        labels.sort(function (a, b) { return order.indexOf(a) - order.indexOf(b); });
        fill(pSel, labels, labels.map(function (l) { var p = policyOf(l); return p ? name(p) : l; }), pSel.value);
      }
      if (level <= 2) fill(seedSel, episodes(sSel.value, pSel.value).map(function (e) { return e.seed; }), null, seedSel.value);
      var ep = episodes(sSel.value, pSel.value).filter(function (e) { return String(e.seed) === seedSel.value; })[0];
      if (level <= 2 && ep) {
        var faulty = ep.onsets.map(function (o) { return o[0]; }).filter(function (j) { return S.joints.indexOf(j) >= 0; });
        fill(jSel, S.joints, S.joints.map(function (j) { return j + (faulty.indexOf(j) >= 0 ? " (faulty)" : ""); }),
          faulty.length ? faulty[0] : (jSel.value || "knee_r"));
      }
      if (ep) draw(ep);
    }
    sSel.onchange = function () { refill(1); };
    pSel.onchange = function () { refill(2); };
    seedSel.onchange = function () { refill(2); };
    jSel.onchange = function () { refill(3); };
    note.textContent = eps.length + " traced episodes (the first seed of each policy and scenario). Each series " +
      "keeps the minimum and maximum of each time bucket (at most " + S.site.points + " points); the FDI and fault " +
      "flags are exact. Drag to zoom, double-click to reset.";
    refill(0);
  }
  var PLOT_CONFIG = {displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d", "toImage"]};
  function layout(ytitle, ep, extra) {
    var shapes = [], ann = [], end = ep._end;
    ep.onsets.forEach(function (o, k) {
      if (end !== undefined && o[1] > end) return;  // scheduled after the episode ended
      shapes.push({type: "line", x0: o[1], x1: o[1], yref: "paper", y0: 0, y1: 1, line: {color: "#c0392b", width: 1, dash: "dot"}});
      ann.push({x: o[1], yref: "paper", y: 1 - 0.09 * k, yanchor: "top", xanchor: "left", text: " onset " + o[0],
        showarrow: false, font: {size: 10, color: "#c0392b"}, bgcolor: "rgba(255,255,255,0.8)"});
    });
    var base = {
      height: 260, margin: {l: 64, r: 12, t: 34, b: 44}, font: {size: 11, family: "system-ui, sans-serif"},
      xaxis: {title: {text: "time (s)"}, zeroline: false}, yaxis: {title: {text: ytitle}, zeroline: false},
      legend: {orientation: "h", x: 0, xanchor: "left", y: 1.02, yanchor: "bottom", font: {size: 10}},
      shapes: shapes, annotations: ann, hovermode: "x unified", paper_bgcolor: "#fff", plot_bgcolor: "#fff"
    };
    Object.keys(extra || {}).forEach(function (k) { base[k] = extra[k]; });
    return base;
  }
  function line(x, y, label, color, dash, unit, width) {
    return {x: x, y: y, name: label, type: "scatter", mode: "lines", line: {color: color, width: width || 1.4, dash: dash || "solid"},
      hovertemplate: "%{y:.4g} " + unit + "<extra>" + label + "</extra>"};
  }
  var JOINT_COLORS = ["#7f7f7f", "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf"];
  function draw(ep) {
    var joint = $("tr-joint").value, plots = $("trace-plots"), want = ground().id + "/" + ep.key + "/" + joint;
    plots.setAttribute("data-loading", want);
    loadTrace(ep).then(function (tr) {
      if (plots.getAttribute("data-loading") !== want) return;  // a later choice won
      var s = tr.series, t = s.time, p = policyOf(ep.label), who = p ? name(p) : ep.label;
      ep._end = t[t.length - 1];
      var tq = s["q_true." + joint], rq = s["q_ref." + joint];
      Plotly.react("plot-tracking", [line(t, rq, "reference", "#444", "dash", "deg"), line(t, tq, who, "#1f77b4", null, "deg")],
        layout(joint + " angle (deg)", ep), PLOT_CONFIG);
      var err = S.joints.map(function (j, k) {
        return s["err." + j] ? line(t, s["err." + j], j, JOINT_COLORS[k], null, "deg", j === joint ? 2 : 1) : null;
      }).filter(Boolean);
      Plotly.react("plot-error", err, layout("q_true \u2212 q_ref (deg)", ep), PLOT_CONFIG);
      var cmd = s["torque_command." + joint], added = s["fault_true." + joint];
      var torque = [line(t, cmd, "command", "#1f77b4", null, "N m")];
      if (cmd && added) {  // delivered = command + the fault's added torque (fault.torque_added)
        torque.push(line(t, cmd.map(function (v, i) { return v === null || added[i] === null ? null : v + added[i]; }),
          "delivered", "#ff7f0e", "dot", "N m"));
      }
      Plotly.react("plot-torque", torque, layout(joint + " torque (N m)", ep), PLOT_CONFIG);
      drawZmp(ep, s);
      drawFault(ep, s, joint);
      drawFdi(ep, tr, t);
      plots.setAttribute("data-episode", want);
      $("trace-note").setAttribute("data-samples", tr.n_samples);
    }).catch(function (e) {
      $("trace-note").textContent = "Could not draw this episode: " + e.message;
    });
  }
  function drawZmp(ep, s) {
    var t = s.time, half = s.support_half;
    if (!half) { Plotly.react("plot-zmp", [], layout("mm", ep, {annotations: [{text: "no ZMP in this trace", showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.5}]}), PLOT_CONFIG); return; }
    var data = [
      {x: t, y: half, type: "scatter", mode: "lines", line: {width: 0}, hoverinfo: "skip", showlegend: false, name: "front edge"},
      {x: t, y: half.map(function (v) { return v === null ? null : -v; }), type: "scatter", mode: "lines", line: {width: 0},
        fill: "tonexty", fillcolor: "rgba(44,160,44,0.18)", name: "support polygon", hovertemplate: "\u00b1%{y:.4g} mm<extra>support</extra>"},
      line(t, s.zmp_rel, "ZMP", "#1f77b4", null, "mm")
    ];
    Plotly.react("plot-zmp", data, layout("ZMP \u2212 support centre (mm)", ep), PLOT_CONFIG);
  }
  function drawFault(ep, s, joint) {
    var t = s.time, truth = s["fault_true." + joint], hat = s["fault_hat." + joint], data = [], ann = [];
    // fault.torque_added: what the fault (and the plant's torque disturbances) add to the command
    data.push(line(t, truth || t.map(function () { return 0; }), "true added torque (delivered \u2212 command)" + (truth ? "" : ": 0"), "#c0392b", null, "N m"));
    if (hat) data.push(line(t, hat, "estimate", "#1f77b4", "dot", "N m"));
    else ann.push({text: "no fault estimator in this policy", showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.85});
    var lay = layout(joint + " fault torque (N m)", ep);
    lay.annotations = lay.annotations.concat(ann);
    Plotly.react("plot-fault", data, lay, PLOT_CONFIG);
  }
  function drawFdi(ep, tr, t) {
    var data = [], ann = [], any = false;
    [["active", "fault active", "rgba(192,57,43,0.35)", 12], ["detected", "FDI flag", "#1f77b4", 5]].forEach(function (k) {
      var iv = tr[k[0]];
      if (!iv) return;
      var x = [], y = [];
      S.joints.forEach(function (j) {
        (iv[j] || []).forEach(function (ab) { x.push(ab[0], ab[1], null); y.push(j, j, null); any = any || k[0] === "detected"; });
      });
      data.push({x: x, y: y, type: "scatter", mode: "lines", name: k[1], line: {color: k[2], width: k[3]},
        hovertemplate: "%{y} %{x:.3f} s<extra>" + k[1] + "</extra>"});
    });
    if (!tr.detected) ann.push({text: "no fault detection in this policy", showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.5});
    else if (!any) ann.push({text: "no FDI flag raised", showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.5});
    var lay = layout("joint", ep, {showlegend: true, yaxis: {type: "category", categoryorder: "array", categoryarray: S.joints.slice().reverse(), range: [-0.5, S.joints.length - 0.5]},
      xaxis: {title: {text: "time (s)"}, range: [t[0], t[t.length - 1]], zeroline: false}, hovermode: "closest"});
    lay.annotations = lay.annotations.concat(ann);
    Plotly.react("plot-fdi", data, lay, PLOT_CONFIG);
  }

  /* ---------- start ---------- */
  function start() {
    S.families.forEach(function (f) { state.families[f] = true; });
    $("footer").innerHTML = "exo_gym " + esc(S.site.exo_gym) + " \u00b7 plotly.js " + esc(S.site.plotly_js) +
      " (bundled) \u00b7 written by <code>" + esc(S.site.command) + "</code>";
    function best(key) { return METRIC[key] ? METRIC[key].direction : "lower"; }
    onSort($("lb-table"), state.sort, best, leaderboard);
    onSort($("walked-table"), state.walkedSort, function (key) { return key === "policy" ? "lower" : "higher"; }, walked);
    provenance();
    metricsTable();
    showGround();
    window.EXO_PAGE = {decode: decodeTrace, state: state};  // for the browser tests
    document.body.setAttribute("data-ready", "1");
  }
  start();
})();
