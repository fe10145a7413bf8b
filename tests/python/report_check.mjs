// Opens a wingfit HTML capture report in headless Chromium and prints, as one JSON object on
// stdout, what a browser saw of it: console errors and warnings, page errors, every request that
// left the report's own file, each section (with a screenshot) and each figure (its data-values,
// what it draws and how large), a full-page screenshot and whether the page prints to PDF.
// It judges nothing: tests/python/test_report.py holds the report to its contract. The exit code
// is non-zero only when this harness itself could not run (no browser, no such file).
//
//   node tests/python/report_check.mjs REPORT.html OUTDIR
//
// Writes OUTDIR/SECTION.png for each section found, OUTDIR/page.png and OUTDIR/report.pdf.
// The browser is Debian's Chromium (/usr/bin/chromium, or $WINGFIT_CHROMIUM), driven by
// playwright-core from tests/node (tests/run_all.sh installs both).

import { createRequire } from "node:module";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { pathToFileURL } from "node:url";

// playwright-core lives in tests/node/node_modules, which an import from this folder would not
// search.
const require = createRequire(new URL("../node/package.json", import.meta.url));
const { chromium } = require("playwright-core");

// The report's sections, in the contract's order.
const SECTIONS = ["capture", "calibration", "bones", "residuals", "angles", "wingbeat", "trajectories", "mesh", "overlay"];
// The SVG elements that draw something: a plot with none of them drew nothing.
const DRAWING = ["path", "polyline", "line", "rect", "circle", "polygon", "text"];
const VIEWPORT = { width: 1280, height: 900 };
// Short, so an element that never becomes visible costs seconds, not the default 30 s.
const STEP_TIMEOUT_MS = 15000;

function usage(msg) {
  process.stderr.write(`${msg}\nusage: node report_check.mjs REPORT.html OUTDIR\n`);
  process.exit(2);
}

const [reportArg, outArg] = process.argv.slice(2);
if (!reportArg || !outArg) usage("two arguments are needed");
const reportPath = path.resolve(reportArg);
if (!fs.existsSync(reportPath) || !fs.statSync(reportPath).isFile()) usage(`${reportPath} is not a file`);
const outDir = path.resolve(outArg);
fs.mkdirSync(outDir, { recursive: true });
const reportUrl = pathToFileURL(reportPath).href;

// The report's own file (with any #fragment) and data: URLs are the only things it may load.
function isOwn(url) {
  if (url.startsWith("data:")) return true;
  const hash = url.indexOf("#");
  return (hash < 0 ? url : url.slice(0, hash)) === reportUrl;
}

const result = {
  report: reportPath,
  url: reportUrl,
  viewport: VIEWPORT,
  browser: null,
  console: [],
  page_errors: [],
  external_requests: [],
  load: null,
  title: null,
  scripts: [],
  url_attributes: [],
  sections: {},
  extra_sections: [],
  figures: [],
  page_png: null,
  pdf: null,
};

// A fresh, empty profile each run: nothing cached or remembered from an earlier report.
const profile = fs.mkdtempSync(path.join(os.tmpdir(), "wingfit-report-chromium-"));
let context;
try {
  // launchPersistentContext is Playwright's way to give Chromium its --user-data-dir.
  context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.WINGFIT_CHROMIUM || "/usr/bin/chromium",
    headless: true,
    viewport: VIEWPORT,
    deviceScaleFactor: 1,
    // This machine's network is closed; without the background-networking flags Chromium keeps
    // trying Google's hosts, and none of that is the report's doing.
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
  result.browser = context.browser()?.version() ?? null;

  // Every request the page makes is seen here, so that none is missed for being slow; one that
  // leaves the report is recorded and refused, so the check never waits on a network.
  await context.route("**/*", (route) => {
    const url = route.request().url();
    return isOwn(url) ? route.continue() : route.abort("blockedbyclient");
  });
  context.on("request", (req) => {
    const url = req.url();
    if (!isOwn(url)) result.external_requests.push({ url, resource_type: req.resourceType(), method: req.method() });
  });

  const page = context.pages()[0] ?? (await context.newPage());
  page.on("console", (msg) => {
    const type = msg.type();
    if (type !== "error" && type !== "warning") return;
    const location = msg.location();
    // Refusing an external request makes Chromium log a load failure; it is marked as the
    // harness's doing, the request itself being what external_requests reports.
    const blocked = msg.text().includes("ERR_BLOCKED_BY_CLIENT") && !isOwn(location.url || reportUrl);
    result.console.push({ type, text: msg.text(), location, blocked_by_harness: blocked });
  });
  page.on("pageerror", (err) => result.page_errors.push({ name: err.name, message: err.message }));
  page.on("websocket", (ws) => result.external_requests.push({ url: ws.url(), resource_type: "websocket", method: "GET" }));

  const response = await page.goto(reportUrl, { waitUntil: "load", timeout: 60000 });
  result.load = { ok: response ? response.ok() : null, status: response ? response.status() : null };
  await page.evaluate(() => document.fonts.ready.then(() => true));

  const seen = await page.evaluate(
    async ({ sections, drawing }) => {
      const box = (el) => {
        const r = el.getBoundingClientRect();
        return { x: r.left + window.scrollX, y: r.top + window.scrollY, width: r.width, height: r.height };
      };
      const text = (el) => (el ? el.textContent.replace(/\s+/g, " ").trim() : null);
      const out = { title: document.title, scripts: [], url_attributes: [], sections: {}, extra_sections: [], figures: [] };

      for (const s of document.querySelectorAll("script")) {
        out.scripts.push({ type: s.getAttribute("type"), src: s.getAttribute("src"), length: s.textContent.length });
      }
      // Attributes that name something to load or go to; the contract allows #fragments and
      // data: URLs only. xmlns declarations name a namespace, not a request, and are not listed.
      for (const el of document.querySelectorAll("*")) {
        for (const a of el.attributes) {
          const name = a.name.toLowerCase();
          if (["src", "href", "xlink:href", "srcset", "poster", "action", "formaction", "data", "background"].includes(name)) {
            out.url_attributes.push({ tag: el.tagName.toLowerCase(), attribute: name, value: a.value.slice(0, 200) });
          }
        }
      }

      const all = [...document.querySelectorAll("section.wf-section")];
      for (const id of sections) {
        const matches = all.filter((s) => s.id === id);
        if (matches.length === 0) {
          out.sections[id] = { present: false };
          continue;
        }
        const s = matches[0];
        const absent = s.querySelectorAll("p.wf-absent");
        out.sections[id] = {
          present: true,
          count: matches.length,
          h2: text(s.querySelector("h2")),
          absent: absent.length ? [...absent].map(text) : null,
          figures: [...s.querySelectorAll("figure.wf-figure")].map((f) => f.id),
          box: box(s),
        };
      }
      out.extra_sections = all.map((s) => s.id).filter((id) => !sections.includes(id));

      for (const f of document.querySelectorAll("figure.wf-figure")) {
        const raw = f.getAttribute("data-values");
        let values = null;
        let valuesError = null;
        if (raw === null) valuesError = "no data-values attribute";
        else {
          try {
            values = JSON.parse(raw);
          } catch (e) {
            valuesError = String(e);
          }
        }
        const svg = f.querySelector("svg");
        const img = f.querySelector("img");
        const fig = {
          id: f.id,
          section: f.closest("section.wf-section")?.id ?? null,
          data_values_raw: raw,
          data_values: values,
          data_values_error: valuesError,
          kind: svg ? "svg" : img ? "img" : null,
          box: box(f),
          media_box: null,
          caption: text(f.querySelector("figcaption")),
        };
        if (svg) {
          fig.media_box = box(svg);
          const counts = {};
          for (const tag of drawing) counts[tag] = svg.getElementsByTagName(tag).length;
          fig.svg_elements = counts;
          fig.svg_drawing_count = Object.values(counts).reduce((a, b) => a + b, 0);
        } else if (img) {
          // A data: image has loaded by the load event; decode() reports one that is corrupt.
          let decodeError = null;
          try {
            await img.decode();
          } catch (e) {
            decodeError = String(e);
          }
          fig.media_box = box(img);
          fig.img_src_prefix = (img.getAttribute("src") || "").slice(0, 40);
          fig.natural_width = img.naturalWidth;
          fig.natural_height = img.naturalHeight;
          fig.img_decode_error = decodeError;
        }
        out.figures.push(fig);
      }
      return out;
    },
    { sections: SECTIONS, drawing: DRAWING },
  );
  Object.assign(result, seen);

  for (const id of SECTIONS) {
    const s = result.sections[id];
    if (!s.present) continue;
    const file = path.join(outDir, `${id}.png`);
    try {
      await page.locator(`section.wf-section[id="${id}"]`).first().screenshot({ path: file, timeout: STEP_TIMEOUT_MS, animations: "disabled" });
      s.screenshot = file;
    } catch (e) {
      s.screenshot = null;
      s.screenshot_error = String(e.message || e);
    }
  }

  const pagePng = path.join(outDir, "page.png");
  try {
    await page.screenshot({ path: pagePng, fullPage: true, timeout: STEP_TIMEOUT_MS, animations: "disabled" });
    result.page_png = pagePng;
  } catch (e) {
    result.page_png_error = String(e.message || e);
  }

  const pdf = path.join(outDir, "report.pdf");
  try {
    await page.pdf({ path: pdf, printBackground: true });
    result.pdf = { path: pdf, bytes: fs.statSync(pdf).size };
  } catch (e) {
    result.pdf = { path: null, bytes: 0, error: String(e.message || e) };
  }
} catch (e) {
  process.stderr.write(`report_check: ${e.stack || e}\n`);
  await context?.close().catch(() => {});
  fs.rmSync(profile, { recursive: true, force: true });
  process.exit(1);
}
await context.close();
fs.rmSync(profile, { recursive: true, force: true });
process.stdout.write(JSON.stringify(result, null, 2) + "\n");
