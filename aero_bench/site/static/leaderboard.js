/* The leaderboard page: tables from the JSON embedded in the page (id "page-data"), sortable columns,
   the condition selector (the paper's Tables II-VII layout, the paper's numbers beside) and the per-policy
   provenance.  Generated data, no network: the page works opened from disk. */
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("page-data").textContent);

  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c];
    });
  }
  function num(v, col) {
    var s = v.toFixed(col.digits);
    if (/^-?0\.?0*$/.test(s)) { s = (0).toFixed(col.digits); v = 0; }  // no "-0.00" from round-off
    return col.signed && v >= 0 ? "+" + s : s;
  }
  function estCell(est, col) {
    if (!est) { return '<td class="num" data-sort="">n/a</td>'; }
    var ci = est[1] !== est[2] ? '<span class="ci">[' + num(est[1], col) + ", " + num(est[2], col) + "]</span>" : "";
    return '<td class="num" data-sort="' + est[0] + '">' + num(est[0], col) + ci + "</td>";
  }
  function vehicle(id) {
    for (var i = 0; i < data.vehicles.length; i++) { if (data.vehicles[i].id === id) { return data.vehicles[i]; } }
    return null;
  }

  /* --- the sortable leaderboard table ------------------------------------------------------------ */
  function sortValue(row, key) {
    if (key === "rank") { return row.rank === null ? Infinity : row.rank; }
    if (key === "name" || key === "kind") { return row[key] || ""; }
    var e = row.values[key];
    return e ? e[0] : null;
  }
  function renderBoard(v, key, dir) {
    var table = document.getElementById("board-" + v.id);
    var heads = [{ key: "rank", label: "#" }, { key: "name", label: "policy" }].concat(v.columns)
      .concat([{ key: "kind", label: "kind" }]);
    var rows = v.rows.slice();
    rows.sort(function (a, b) {
      var x = sortValue(a, key), y = sortValue(b, key);
      if (x === null && y === null) { return 0; }
      if (x === null) { return 1; }
      if (y === null) { return -1; }
      var c = x < y ? -1 : x > y ? 1 : 0;
      return dir === "ascending" ? c : -c;
    });
    var h = "<thead><tr>" + heads.map(function (c) {
      var sort = c.key === key ? ' aria-sort="' + dir + '"' : "";
      return '<th class="sortable" data-key="' + esc(c.key) + '"' + sort + '><button type="button">' +
        esc(c.label) + "</button></th>";
    }).join("") + "</tr></thead><tbody>";
    rows.forEach(function (r) {
      var cls = (r.rank === null ? "unranked" : "") + (r.name === v.reference_policy ? " reference" : "");
      h += '<tr class="' + cls.trim() + '" data-policy="' + esc(r.name) + '"><td class="num" data-sort="' +
        (r.rank === null ? "" : r.rank) + '">' + (r.rank === null ? "-" : r.rank) + "</td><td>" + esc(r.name) +
        (r.rank === null ? ' <span class="badge">' + esc(r.realisable === false ? "not realisable" : r.env_id) +
          "</span>" : "") + "</td>";
      v.columns.forEach(function (c) { h += estCell(r.values[c.key], c); });
      h += "<td>" + esc(r.kind || "") + "</td></tr>";
    });
    table.innerHTML = h + "</tbody>";
    table.dataset.sortKey = key;
    table.dataset.sortDir = dir;
    Array.prototype.forEach.call(table.querySelectorAll("th.sortable button"), function (b) {
      b.addEventListener("click", function () {
        var k = b.parentNode.dataset.key;
        var d = k === key ? (dir === "ascending" ? "descending" : "ascending")
          : (k === "rank" || k === "name" || k === "kind" ? "ascending" : "descending");
        renderBoard(v, k, d);
      });
    });
  }

  /* --- one condition: every policy, the paper's H-infinity row beside ---------------------------- */
  var CONDITION_KEYS = ["road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
    "alpha_saturation_fraction"];
  function condColumns(v) {
    return CONDITION_KEYS.map(function (k) {
      for (var i = 0; i < v.columns.length; i++) { if (v.columns[i].key === k) { return v.columns[i]; } }
      return null;
    });
  }
  var PAPER_COLS = [{ digits: 2, signed: true }, { digits: 2, signed: true }, { digits: 0, signed: false }];
  function renderCondition(v, value) {
    var parts = value.split("/"), table = null, cond = null;
    v.tables.forEach(function (t) {
      if (t.id === parts[0]) {
        table = t;
        t.conditions.forEach(function (c) { if (c.id === parts[1]) { cond = c; } });
      }
    });
    var cols = condColumns(v);
    var out = document.getElementById("cond-table-" + v.id);
    var cap = esc(table.title) + " layout, " + esc(table.vary_label) + " " + esc(cond.label) + " (" +
      esc(table.fixed) + ")";
    var h = "<caption>" + cap + "</caption><thead><tr><th>policy</th>" + cols.map(function (c) {
      return "<th>" + esc(c.label) + "</th>";
    }).join("") + "</tr></thead><tbody>";
    if (cond.paper) {
      h += '<tr class="paper"><td>paper H&infin; (Table ' + esc(table.paper_table) + ", as printed)</td>" +
        cond.paper.map(function (p, i) { return '<td class="num">' + num(p, PAPER_COLS[i]) + "</td>"; }).join("") +
        '<td class="num">n/a</td></tr>';
    }
    v.rows.forEach(function (r) {
      var per = r.conditions[cond.id] || {};
      h += '<tr data-policy="' + esc(r.name) + '"' + (r.rank === null ? ' class="unranked"' : "") + "><td>" +
        esc(r.name) + "</td>" + cols.map(function (c) { return estCell(per[c.key], c); }).join("") + "</tr>";
    });
    out.innerHTML = h + "</tbody>";
    out.dataset.condition = value;
  }

  /* --- one policy: its provenance and the paper's Tables layout with the paper's numbers ---------- */
  function renderPolicy(v, name) {
    var r = null;
    v.rows.forEach(function (x) { if (x.name === name) { r = x; } });
    var s = data.suite, run = data.run;
    var prov = [["policy id", r.policy_id], ["kind", r.kind], ["observation set", r.observation],
      ["environment", r.env_id], ["agent file sha256", r.file_sha256 || "- (built in: the code fingerprint)"],
      ["agent file", r.path || "-"], ["episodes", r.episodes],
      ["suite", s.name + " version " + s.version + (s.registered ? "" : " (UNREGISTERED)")],
      ["suite sha256", s.content_hash], ["commit", run.commit || "unknown"],
      ["code fingerprint", run.code_fingerprint], ["run created", run.created]];
    var h = '<dl class="prov">' + prov.map(function (p) {
      return "<dt>" + esc(p[0]) + "</dt><dd>" + (p[0].indexOf("sha256") >= 0 || p[0] === "commit" ||
        p[0] === "policy id" || p[0] === "code fingerprint" ? "<code>" + esc(p[1]) + "</code>" : esc(p[1])) + "</dd>";
    }).join("") + "</dl>";
    var cols = condColumns(v);
    v.tables.forEach(function (t) {
      h += '<div class="table-wrap"><table class="layout"><caption>' + esc(t.title) + " layout (" + esc(t.fixed) +
        ")</caption><thead><tr><th>" + esc(t.vary_label) + "</th>" +
        cols.map(function (c) { return "<th>" + esc(c.label) + "</th>"; }).join("") +
        "<th>paper H&infin; RH %</th><th>paper H&infin; comfort %</th><th>paper H&infin; power W</th></tr></thead><tbody>";
      t.conditions.forEach(function (c) {
        var per = r.conditions[c.id] || {};
        h += "<tr><td>" + esc(c.label) + "</td>" + cols.map(function (k) { return estCell(per[k.key], k); }).join("") +
          (c.paper ? c.paper.map(function (p, i) { return '<td class="num">' + num(p, PAPER_COLS[i]) + "</td>"; }).join("")
            : '<td class="num">n/a</td><td class="num">n/a</td><td class="num">n/a</td>') + "</tr>";
      });
      h += "</tbody></table></div>";
    });
    var out = document.getElementById("policy-detail-" + v.id);
    out.innerHTML = h;
    out.dataset.policy = name;
  }

  data.vehicles.forEach(function (v) {
    renderBoard(v, "rank", "ascending");
    var cs = document.getElementById("cond-" + v.id);
    renderCondition(v, cs.value);
    cs.addEventListener("change", function () { renderCondition(v, cs.value); });
    var ps = document.getElementById("policy-" + v.id);
    renderPolicy(v, ps.value);
    ps.addEventListener("change", function () { renderPolicy(v, ps.value); });
  });
  document.body.dataset.ready = "1";
  window.aeroLeaderboard = { data: data, vehicle: vehicle };
})();
