// Self-check of the page (no effect on what is shown): every map marker
// must lead to an entrance card, and every card must hold its picture.
(function () {
  var problems = [];
  var cards = document.querySelectorAll("article.card");
  var markers = document.querySelectorAll("svg.map a.mk");
  var expected = Number(document.body.getAttribute("data-entrances"));
  if (cards.length !== expected) problems.push("cards " + cards.length + " of " + expected);
  markers.forEach(function (m) {
    var id = "entrance-" + m.getAttribute("data-id");
    if (m.getAttribute("href") !== "#" + id || !document.getElementById(id)) problems.push("marker " + id);
  });
  cards.forEach(function (c) {
    var svg = c.querySelector("svg.prof");
    if (!svg || svg.getBoundingClientRect().width <= 0) problems.push("picture " + c.id);
  });
  document.body.setAttribute("data-markers", String(markers.length));
  document.body.setAttribute("data-check", problems.length ? "failed: " + problems.join("; ") : "ok");
})();
