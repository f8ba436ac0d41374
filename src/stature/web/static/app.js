/* stature web app: upload forms with progress, job polling, charts. No external resources. */
"use strict";

function enhanceForm(form) {
  const errorBox = form.querySelector("[data-error]");
  const bar = form.querySelector("[data-upload]");
  const button = form.querySelector("button[type=submit]");
  const maxBytes = Number(form.dataset.maxBytes || 0);
  function fail(message) {
    errorBox.textContent = message;
    errorBox.hidden = false;
    bar.hidden = true;
    button.disabled = false;
    errorBox.focus && errorBox.focus();
  }
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const file = form.querySelector("input[type=file]");
    if (maxBytes && file && file.files[0] && file.files[0].size > maxBytes) {
      fail(`the file is ${(file.files[0].size / 1048576).toFixed(1)} MB; this server takes at most ${(maxBytes / 1048576).toFixed(1)} MB`);
      return;
    }
    errorBox.hidden = true;
    button.disabled = true;
    bar.hidden = false;
    bar.value = 0;
    const xhr = new XMLHttpRequest();
    xhr.open("POST", form.action);
    xhr.setRequestHeader("Accept", "application/json");
    xhr.upload.addEventListener("progress", (e) => { if (e.lengthComputable) bar.value = e.loaded / e.total; });
    xhr.addEventListener("load", () => {
      let body = {};
      try { body = JSON.parse(xhr.responseText); } catch (e) { /* not JSON */ }
      if (xhr.status >= 200 && xhr.status < 300 && body.page) {
        window.location.assign(body.page);
      } else {
        fail(body.error || `the server answered ${xhr.status}`);
      }
    });
    xhr.addEventListener("error", () => fail("the upload failed: the server could not be reached"));
    xhr.send(new FormData(form));
  });
}

function pollJob(section) {
  const bar = document.getElementById("job-progress");
  const percent = document.getElementById("job-percent");
  const badge = document.getElementById("job-status");
  const started = section.dataset.status;
  async function tick() {
    try {
      const response = await fetch(section.dataset.poll, { headers: { Accept: "application/json" } });
      const job = await response.json();
      if (bar) bar.value = job.progress;
      if (percent) percent.textContent = `${Math.round(job.progress * 100)} %`;
      if (badge) { badge.textContent = job.status; badge.className = `badge badge-${job.status}`; }
      if (job.status !== started && !["queued", "running"].includes(job.status)) {
        window.location.reload();
        return;
      }
      if (job.status !== started) section.dataset.status = job.status;
    } catch (e) { /* the server may be restarting: keep trying */ }
    setTimeout(tick, 1000);
  }
  setTimeout(tick, 700);
}

const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

function readJSON(id) {
  const node = document.getElementById(id);
  return node ? JSON.parse(node.textContent) : null;
}

function xyChart(canvas, datasets, xTitle, yTitle) {
  return new Chart(canvas, {
    type: "scatter",
    data: { datasets },
    options: {
      animation: false, maintainAspectRatio: false,
      scales: {
        x: { type: "linear", title: { display: true, text: xTitle } },
        y: { title: { display: true, text: yTitle } },
      },
    },
  });
}

function calibrationCharts() {
  const data = readJSON("cf-data");
  if (!data || !window.Chart) return;
  const datasets = [{
    type: "scatter", label: "marker sightings", data: data.observations,
    backgroundColor: "#333", pointRadius: 3,
  }];
  Object.entries(data.curves).forEach(([name, points], i) => {
    datasets.push({
      type: "line", label: name + (name === data.chosen_rule ? " (chosen)" : ""), data: points,
      borderColor: COLORS[i % COLORS.length], borderWidth: name === data.chosen_rule ? 3 : 1.5,
      pointRadius: 0, fill: false, borderDash: name === data.chosen_rule ? [] : [5, 4],
    });
  });
  xyChart(document.getElementById("cf-chart"), datasets, "ground distance from the frame's bottom (px)",
          "Cf (mm per pixel)");
  const residualCanvas = document.getElementById("residual-chart");
  if (residualCanvas && data.residuals.length) {
    xyChart(residualCanvas, [{ label: `observed − ${data.chosen_rule}`, data: data.residuals, backgroundColor: "#d62728" }],
            "ground distance (px)", "residual (mm per pixel)");
  }
}

function heightChart() {
  const data = readJSON("height-data");
  if (!data || !window.Chart) return;
  const datasets = [];
  data.people.forEach((person, i) => {
    const color = COLORS[i % COLORS.length];
    datasets.push({
      type: "scatter", label: `person ${person.id}`, data: person.points,
      backgroundColor: color, pointRadius: 2,
    });
    if (person.average.length) {
      datasets.push({
        type: "line", label: `person ${person.id} average ${person.height_m.toFixed(3)} m`, data: person.average,
        borderColor: color, borderDash: [6, 4], borderWidth: 2, pointRadius: 0, fill: false,
      });
    }
  });
  xyChart(document.getElementById("height-chart"), datasets, "frame", "height (m)");
}

function markPoints() {
  const section = document.getElementById("points");
  if (!section) return;
  const job = section.dataset.job;
  const last = Number(section.dataset.frames) - 1;
  const canvas = document.getElementById("points-canvas");
  const ctx = canvas.getContext("2d");
  const frameInput = document.getElementById("points-frame");
  const personInput = document.getElementById("points-person");
  const walkingInput = document.getElementById("points-walking");
  const hint = document.getElementById("points-hint");
  const tbody = document.querySelector("#points-table tbody");
  const errorBox = document.getElementById("points-error");
  const resultList = document.getElementById("points-result");
  const saved = readJSON("points-data") || { points: [] };
  const pairs = saved.points.map((p) => ({ ...p, walking: p.walking !== false && p.walking !== 0 }));
  const image = new Image();
  let head = null;

  function frame() { return Math.max(0, Math.min(last, Math.round(Number(frameInput.value) || 0))); }
  function draw() {
    if (!image.naturalWidth) return;
    canvas.width = image.naturalWidth;
    canvas.height = image.naturalHeight;
    ctx.drawImage(image, 0, 0);
    const mark = (x, y, color) => { ctx.beginPath(); ctx.arc(x, y, 4, 0, 2 * Math.PI); ctx.fillStyle = color; ctx.fill(); };
    pairs.filter((p) => p.frame === frame()).forEach((p) => {
      ctx.strokeStyle = "#ffdd00"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(p.head_x, p.head_y); ctx.lineTo(p.foot_x, p.foot_y); ctx.stroke();
      mark(p.head_x, p.head_y, "#d62728"); mark(p.foot_x, p.foot_y, "#1f77b4");
      ctx.fillStyle = "#fff"; ctx.font = "14px sans-serif"; ctx.fillText(`#${p.person}`, p.head_x + 6, p.head_y - 6);
    });
    if (head) mark(head.x, head.y, "#d62728");
  }
  function load() {
    head = null;
    hint.textContent = "Click the top of the head.";
    frameInput.value = frame();
    image.src = `/api/measurements/${job}/video-frames/${frame()}.jpg`;
  }
  function renderTable() {
    tbody.replaceChildren(...pairs.map((p, i) => {
      const tr = document.createElement("tr");
      [p.person, p.frame, `${p.head_x.toFixed(1)}, ${p.head_y.toFixed(1)}`, `${p.foot_x.toFixed(1)}, ${p.foot_y.toFixed(1)}`,
       p.walking ? "yes" : "no"].forEach((text) => {
        const td = document.createElement("td"); td.textContent = text; tr.appendChild(td);
      });
      const td = document.createElement("td");
      const button = document.createElement("button");
      button.type = "button"; button.className = "secondary"; button.textContent = "Remove";
      button.setAttribute("aria-label", `remove pair ${i + 1}`);
      button.addEventListener("click", () => { pairs.splice(i, 1); renderTable(); draw(); });
      td.appendChild(button); tr.appendChild(td);
      return tr;
    }));
  }
  function showResult(result) {
    resultList.replaceChildren(...(result ? result.people : []).map((p) => {
      const li = document.createElement("li");
      li.className = "person";
      const half = (p.interval_m[1] - p.interval_m[0]) / 2;
      li.innerHTML = `<span class="pid"></span><strong class="height"></strong><small></small>`;
      li.querySelector(".pid").textContent = `Person ${p.id} (hand-marked)`;
      li.querySelector(".height").textContent = `${p.height_m.toFixed(3)} ± ${half.toFixed(3)} m`;
      li.querySelector("small").textContent = `${p.n_pairs} pair${p.n_pairs === 1 ? "" : "s"}`;
      return li;
    }));
  }
  canvas.addEventListener("click", (event) => {
    const box = canvas.getBoundingClientRect();
    const x = (event.clientX - box.left) * canvas.width / box.width;
    const y = (event.clientY - box.top) * canvas.height / box.height;
    if (!head) {
      head = { x, y };
      hint.textContent = "Now click the ground between the feet.";
    } else {
      pairs.push({ person: personInput.value.trim() || "1", frame: frame(), head_x: head.x, head_y: head.y,
                   foot_x: x, foot_y: y, walking: walkingInput.checked });
      head = null;
      hint.textContent = "Pair added. Click the next head, or pick another frame.";
      renderTable();
    }
    draw();
  });
  image.addEventListener("load", draw);
  frameInput.addEventListener("change", load);
  document.getElementById("points-measure").addEventListener("click", async () => {
    errorBox.hidden = true;
    const response = await fetch(`/api/measurements/${job}/points`, {
      method: "POST", headers: { "Content-Type": "application/json", Accept: "application/json" },
      body: JSON.stringify({ points: pairs }),
    });
    const body = await response.json();
    if (!response.ok) { errorBox.textContent = body.error; errorBox.hidden = false; return; }
    showResult(body.result);
  });
  renderTable();
  showResult(saved.result);
  load();
}

document.addEventListener("DOMContentLoaded", () => {
  document.querySelectorAll("form[data-enhance]").forEach(enhanceForm);
  const job = document.getElementById("job");
  if (job && ["queued", "running"].includes(job.dataset.status)) pollJob(job);
  calibrationCharts();
  heightChart();
  markPoints();
  document.body.dataset.ready = "true";
});
