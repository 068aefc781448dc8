"""The stylesheet and the script of the HTML pages (``orbit eval --html``, the annotation report,
the clip gallery): inlined into each page, so a report folder is self-contained (no CDN, no network).

The script, plain JavaScript:

* sorts a ``table.sortable`` by a column when its header is clicked (again: the other way). A
  cell sorts by its ``data-value`` (a JSON number; ``null`` sorts last), else ``data-sort``,
  else its text.
* filters the rows of ``table.filterable`` by the ``select.tag-filter`` whose ``data-table``
  names the table: a row is shown when its ``data-tags`` (space-separated) holds the chosen
  tag; ``""`` shows every row, ``"-"`` the rows without a tag.
"""

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em; color: #1b1b1b;
       background: #fff; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
p.meta { color: #555; margin: 0.2em 0; font-size: 0.9em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
th, td { border: 1px solid #d0d0d0; padding: 3px 7px; text-align: right; vertical-align: middle; }
th { background: #f0f2f5; cursor: pointer; user-select: none; white-space: nowrap; }
th.sorted-asc::after { content: " \\25B2"; } th.sorted-desc::after { content: " \\25BC"; }
td.name, th.name, td.text { text-align: left; }
td.easiest { color: #1a56c4; font-weight: 600; } td.hardest { color: #c41a1a; font-weight: 600; }
td.failed { color: #c41a1a; } td.ok { color: #1a7f37; }
img.strip { height: 56px; display: block; } img.top { height: 120px; display: block; }
img.figure { max-width: 640px; width: 100%; border: 1px solid #ddd; }
.tag { display: inline-block; background: #eef1f6; border-radius: 3px; padding: 0 4px; margin: 1px;
       font-size: 0.9em; }
.warn { color: #8a5a00; } .none { color: #999; }
.cards { display: flex; flex-wrap: wrap; gap: 12px; }
.card { border: 1px solid #d0d0d0; border-radius: 4px; padding: 8px; width: 340px; font-size: 0.85em; }
.card img { max-width: 100%; display: block; margin-bottom: 4px; }
.card table { margin: 4px 0 0 0; } .card th { cursor: default; text-align: left; }
table.grid > tbody { display: flex; flex-wrap: wrap; gap: 12px; } table.grid > tbody > tr { display: block; }
table.grid > tbody > tr > td { border: none; padding: 0; }
[hidden] { display: none !important; }
"""

JS = """
(function () {
  function key(cell) {
    if (!cell) return [2, ""];
    if (cell.hasAttribute("data-value")) {
      var v = JSON.parse(cell.getAttribute("data-value"));
      return v === null ? [1, 0] : [0, v];
    }
    if (cell.hasAttribute("data-sort")) return [0, cell.getAttribute("data-sort")];
    return [0, cell.textContent.trim()];
  }
  function compare(a, b) {
    if (a[0] !== b[0]) return a[0] - b[0];
    if (typeof a[1] === "number" && typeof b[1] === "number") return a[1] - b[1];
    return String(a[1]).localeCompare(String(b[1]), undefined, {numeric: true});
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    var heads = table.tHead ? table.tHead.rows[table.tHead.rows.length - 1].cells : [];
    Array.prototype.forEach.call(heads, function (th, col) {
      th.addEventListener("click", function () {
        var asc = !th.classList.contains("sorted-asc");
        Array.prototype.forEach.call(heads, function (h) { h.classList.remove("sorted-asc", "sorted-desc"); });
        th.classList.add(asc ? "sorted-asc" : "sorted-desc");
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        rows.sort(function (r1, r2) {
          var c = compare(key(r1.cells[col]), key(r2.cells[col]));
          return asc ? c : -c;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
  document.querySelectorAll("select.tag-filter").forEach(function (sel) {
    sel.addEventListener("change", function () {
      var table = document.getElementById(sel.getAttribute("data-table"));
      var want = sel.value, shown = 0;
      Array.prototype.forEach.call(table.tBodies[0].rows, function (row) {
        var tags = (row.getAttribute("data-tags") || "").split(" ").filter(Boolean);
        var show = want === "" || (want === "-" ? tags.length === 0 : tags.indexOf(want) >= 0);
        row.hidden = !show;
        if (show) shown += 1;
      });
      var count = document.getElementById(sel.getAttribute("data-table") + "-count");
      if (count) count.textContent = shown + " shown";
    });
  });
})();
"""
