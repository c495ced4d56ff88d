// The render gallery in headless Chromium: upload the bundled Cornell box, render it at
// `preview`, watch the progress move and the image appear, render it again, compare the
// two, cancel a third. Screenshots go to target/screenshots (and docs/gallery.png with
// MANYLIGHTS_SCREENSHOT_DOCS=1). Run by tools/test.sh; needs MANYLIGHTS_CLI and
// playwright-core on NODE_PATH.
"use strict";
const { chromium } = require("playwright-core");
const { spawn } = require("child_process");
const fs = require("fs");
const os = require("os");
const path = require("path");

const root = path.resolve(__dirname, "../../..");
const shots = path.join(root, "target/screenshots");
fs.mkdirSync(shots, { recursive: true });

function startServer(data) {
  return new Promise((resolve, reject) => {
    const child = spawn(process.env.MANYLIGHTS_CLI, ["serve", "--open", "--listen", "127.0.0.1:0", "--data", data, "--threads", "2"],
      { stdio: ["ignore", "pipe", "inherit"] });
    let out = "";
    child.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/http:\/\/(\S+)/);
      if (m) resolve({ child, url: "http://" + m[1] });
    });
    child.on("exit", (c) => reject(new Error("the server ended (" + c + ")")));
    setTimeout(() => reject(new Error("the server did not start")), 30000);
  });
}

function check(cond, what) {
  if (!cond) throw new Error("gallery test: " + what);
  console.log("  ok: " + what);
}

(async () => {
  const data = fs.mkdtempSync(path.join(os.tmpdir(), "manylights-gallery-"));
  const { child, url } = await startServer(data);
  // the server goes with this process, however it ends
  process.on("exit", () => child.kill());
  let browser = null;
  let failed = null;
  try {
    browser = await chromium.launch({
      executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
      args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
    });
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(e.message));
    page.on("dialog", (d) => d.accept(d.type() === "prompt" ? (d.message().startsWith("Resolution") ? "" : "preview") : undefined));
    await page.goto(url + "/");
    check((await page.title()).includes("manylights"), "the gallery opens");

    // upload the Cornell box
    await page.setInputFiles("#files", path.join(root, "scenes/cbox/cbox.xml"));
    await page.fill("#scene-name", "Cornell box");
    await page.click("#upload-btn");
    await page.waitForSelector("#upload-msg.ok", { timeout: 60000 });
    await page.waitForSelector(".scene[data-scene]");
    check((await page.textContent(".scene .scene-name")) === "Cornell box", "the uploaded scene is listed");

    // a preview render: progress moves, the image appears
    await page.selectOption(".scene .quality", "preview");
    await page.fill(".scene .res", "320x320");
    await page.click(".scene .render");
    await page.waitForSelector(".card[data-job]");
    const seen = new Set();
    const t0 = Date.now();
    while (Date.now() - t0 < 120000) {
      const badge = await page.textContent(".card .badge");
      const w = await page.evaluate(() => { const f = document.querySelector(".card .progress > div"); return f ? f.style.width : null; });
      if (w) seen.add(w);
      if (badge === "done") break;
      await page.waitForTimeout(100);
    }
    check(await page.textContent(".card .badge") === "done", "the render finishes");
    check(seen.size >= 1, "progress was shown (" + Array.from(seen).join(", ") + ")");
    await page.waitForSelector(".card .thumb img", { timeout: 20000 });
    const natural = await page.evaluate(() => document.querySelector(".card .thumb img").naturalWidth);
    check(natural > 0, "the thumbnail shows the image (" + natural + " px wide)");

    // open it
    await page.click(".card .thumb");
    await page.waitForSelector("#stage img", { timeout: 20000 });
    await page.waitForFunction(() => { const im = document.querySelector("#stage img"); return im && im.complete && im.naturalWidth === 320; }, null, { timeout: 20000 });
    const infoText = await page.textContent("#viewer-info");
    check(infoText.includes("320×320") && infoText.includes("Download EXR"), "the viewer shows the 320×320 image, its details and downloads");
    await page.screenshot({ path: path.join(shots, "viewer.png") });
    await page.click("#viewer-close");

    // a second render (draft), then compare the two side by side
    await page.selectOption(".scene .quality", "draft");
    await page.click(".scene .render");
    await page.waitForFunction(() => document.querySelectorAll(".card .badge").length === 2 &&
      Array.from(document.querySelectorAll(".card .badge")).every((b) => b.textContent === "done"), null, { timeout: 180000 });
    const picks = await page.$$(".card .actions button:text-is('Pick')");
    check(picks.length === 2, "both renders can be picked");
    await picks[0].click();
    await (await page.$$(".card .actions button:text-is('Pick')"))[0].click();
    check((await page.$$(".card.picked")).length === 2, "both cards show as picked");
    check(!(await page.isDisabled("#compare-btn")), "two picked renders can be compared");
    await page.click("#compare-btn");
    await page.waitForSelector(".compare .handle");
    await page.waitForTimeout(500);
    const slider = await page.$("#viewer-info input[type=range]");
    await slider.fill("300");
    await page.waitForTimeout(200);
    const left = await page.evaluate(() => document.querySelector(".compare .handle").style.left);
    check(left && left !== "0px", "the comparison slider moves (" + left + ")");
    await page.screenshot({ path: path.join(shots, "compare.png") });
    await page.click("#viewer-close");

    // a long render, cancelled
    await page.selectOption(".scene .quality", "final");
    await page.fill(".scene .res", "640x640");
    await page.click(".scene .render");
    await page.waitForFunction(() => document.querySelectorAll(".card").length === 3, null, { timeout: 20000 });
    await page.waitForSelector(".card .actions button.danger", { timeout: 20000 });
    await page.click(".card .actions button.danger");
    await page.waitForFunction(() => document.querySelector(".card .badge").textContent === "cancelled", null, { timeout: 60000 });
    check(true, "a render can be cancelled");
    await page.screenshot({ path: path.join(shots, "gallery.png") });
    if (process.env.MANYLIGHTS_SCREENSHOT_DOCS) fs.copyFileSync(path.join(shots, "gallery.png"), path.join(root, "docs/gallery.png"));
    check(errors.length === 0, "no script errors (" + errors.join("; ") + ")");
  } catch (e) {
    failed = e;
  } finally {
    if (browser) await browser.close();
    child.kill();
    fs.rmSync(data, { recursive: true, force: true });
  }
  if (failed) { console.error(failed); process.exit(1); }
  console.log("gallery test passed; screenshots in " + shots);
})();
