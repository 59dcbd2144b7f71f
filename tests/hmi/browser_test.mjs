// The cstr-hmi page in headless chromium: loads without console errors, the trend's newest point
// advances, Swap puts the hybrid in charge (checked with cstrctl over DDS, not through the page),
// an unreachable setpoint shows the supervisor's refusal, a viewer's Swap is refused and changes
// nothing, and the operator's action is in the page's event log with the user's name (the
// supervisor's event: "by alice via cstr-hmi"). The review
// panel of a cstr-hmi started with --historian-db draws the recorded samples.
// At 1280x800 (a common operator screen): every Swap button lies inside the viewport and its card,
// the page has no horizontal scroll, and no two event labels on the trend overlap (DOM geometry).
// The engineer's tune form: hidden for an operator and a viewer; shown, and its answers (409, 400,
// 200, a force confirmed or not) shown verbatim, with /loops and /tune answered by the test
// (request interception, the contract of docs/hmi.md); and against the real server as carol.
import { execFile, execFileSync } from 'node:child_process';
import puppeteer from 'puppeteer-core';

const { HMI_URL, REVIEW_URL, OPERATOR_TOKEN, VIEWER_TOKEN, ENGINEER_TOKEN, CSTRCTL, DOMAIN, CHROMIUM, SCREENSHOT, SECURITY } = process.env;
// cstrctl on the same (secured) domain as the loop.
const CSTRCTL_ARGS = ['--domain', DOMAIN, ...(SECURITY ? ['--security', SECURITY] : [])];
const VIEWPORT = { width: 1280, height: 800 };
const failures = [];
function check(name, ok, detail = '') {
  console.log((ok ? 'ok    ' : 'FAIL  ') + name + (ok ? '' : '\n      ' + String(detail).slice(0, 1500)));
  if (!ok) failures.push(name);
}

// The loop as the supervisor reports it over DDS: the test's own view, not the page's.
function status() {
  const out = execFileSync(CSTRCTL, [...CSTRCTL_ARGS, '--timeout', '20', 'status', '--json'], { encoding: 'utf8', timeout: 30000 });
  return JSON.parse(out).body;
}

async function signIn(page, token, errors, url = HMI_URL) {
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.setViewport(VIEWPORT);
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForSelector('#login[open]', { timeout: 10000 });
  await page.type('#token', token);
  await page.click('#login-form button[type=submit]');
  // Signed in when the controllers' table shows both controllers.
  await page.waitForFunction(() => document.querySelectorAll('#controllers tbody tr[data-controller]').length >= 2, { timeout: 20000 });
}

// The page's geometry as the browser laid it out: each Swap button's box against the viewport and
// its card (section), the page's scroll width, and the boxes of the trend's visible mark labels.
const geometry = (page) => page.evaluate(() => {
  window.scrollTo(0, 0);  // the top of the page, as an operator first sees it
  const box = (r) => ({ left: r.left, right: r.right, top: r.top, bottom: r.bottom });
  const inside = (a, b) => a.left >= b.left - 0.5 && a.right <= b.right + 0.5 && a.top >= b.top - 0.5 && a.bottom <= b.bottom + 0.5;
  const view = { left: 0, top: 0, right: document.documentElement.clientWidth, bottom: window.innerHeight };
  const swaps = [...document.querySelectorAll('button.swap')].map((b) => {
    const r = box(b.getBoundingClientRect()), card = box(b.closest('section').getBoundingClientRect());
    return { controller: b.dataset.controller, box: r, card, inView: inside(r, view), inCard: inside(r, card) };
  });
  const over = box(document.querySelector('#trend-cb .u-over').getBoundingClientRect());
  const labels = [...document.querySelectorAll('#trend-cb .mark-label')]
    .filter((e) => !e.hidden && e.getClientRects().length > 0)
    .map((e) => ({ text: e.textContent, title: e.title, box: box(e.getBoundingClientRect()) }));
  const overlaps = [];
  for (let i = 0; i < labels.length; i++) {
    for (let j = i + 1; j < labels.length; j++) {
      const a = labels[i].box, b = labels[j].box;
      if (a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom) overlaps.push([labels[i].text, labels[j].text]);
    }
  }
  return { view, swaps, labels, overlaps, marks: (window.hmi.markLines || []).length,
    labelsInPlot: labels.every((l) => l.box.left >= over.left - 0.5 && l.box.right <= over.right + 0.5),
    scrollWidth: document.documentElement.scrollWidth };
});

function checkGeometry(g, when) {
  check(`${when}: every Swap button lies inside the 1280x800 viewport and inside its card`,
    g.swaps.length >= 1 && g.swaps.every((b) => b.inView && b.inCard), JSON.stringify({ view: g.view, swaps: g.swaps }));
  check(`${when}: the page has no horizontal scroll at 1280 px`, g.scrollWidth <= g.view.right, `scrollWidth ${g.scrollWidth}`);
  check(`${when}: no two visible event labels on the trend overlap`,
    g.marks >= 3 && g.overlaps.length === 0, JSON.stringify({ marks: g.marks, overlaps: g.overlaps, labels: g.labels }));
  // Three rows of labels: at least three of the crowded marks are named (some maybe abbreviated),
  // inside the plot, and each names its event in full on hover (title).
  check(`${when}: the marks are labelled inside the plot, with the full event on hover`,
    g.marks >= 3 && g.labels.length >= 3 && g.labelsInPlot && g.labels.every((l) => / \S+: /.test(l.title)),
    JSON.stringify(g.labels));
}

// The tune form is not on the page (or hidden): what an operator and a viewer get.
const tuneHidden = (page) => page.evaluate(() => {
  const e = document.getElementById('tune');
  return !e || (e.hidden && e.getClientRects().length === 0);
});

const waitText = (page, id, re, timeout = 15000) => page.waitForFunction(
  (i, src) => new RegExp(src).test(document.getElementById(i).textContent), { timeout }, id, re.source).catch(() => {});

const newest = (page) => page.evaluate(() => {
  const s = window.hmi.data.seq;
  return s.length ? s[s.length - 1] : 0;
});
const resultText = (page) => page.$eval('#action-result', (e) => e.textContent);

// Console errors other than chromium's line for a refusal the step asked for.
// The controllers' card (the tune form in it) as a screenshot beside SCREENSHOT, named with `suffix`.
async function shootSide(page, suffix) {
  if (!SCREENSHOT) return;
  const path = SCREENSHOT.replace(/(\.png)?$/, suffix + '.png');
  await (await page.$('#side')).screenshot({ path });
  console.log('screenshot: ' + path);
}

const unexpected = (errors) => errors.filter((e) => !/^Failed to load resource: the server responded with a status of (400|409)/.test(e));

async function setValue(page, selector, value) {
  // Focused first, as a person clicks before typing: the page leaves a focused field alone.
  await page.focus(selector);
  await page.$eval(selector, (e) => { e.value = ''; });
  await page.keyboard.type(value);
}

// Submits the tune form; with force, answers the confirmation with `confirm` (true: Force it).
async function submitTune(page, { force = false, confirm = true } = {}) {
  await page.$eval('#tune-result', (e) => { e.textContent = ''; });
  if (force) await page.click('#tune-force');
  await page.click('#tune-form button[type=submit]');
  let asked = '';
  if (force) {
    await page.waitForSelector('#force-confirm[open]', { timeout: 5000 });
    asked = await page.$eval('#force-what', (e) => e.textContent);
    await page.click(confirm ? '#force-yes' : '#force-confirm button[value=cancel]');
  }
  await page.waitForFunction(() => /: (?!sent, waiting)|refused|not sent/.test(document.getElementById('tune-result').textContent),
    { timeout: 15000 }).catch(() => {});
  return { asked, shown: await page.$eval('#tune-result', (e) => e.textContent), reply: await page.evaluate(() => window.hmi.lastAction) };
}

// The tune form against the API's contract, before the server has it: the test answers
// GET /api/v1/loops (the real reply plus user carol, an engineer) and POST .../tune; everything
// else goes to the real server with alice's token.
async function tuneWithAnsweredServer(browser) {
  const context = await browser.createBrowserContext();
  const page = await context.newPage();
  const loops = await (await fetch(new URL('api/v1/loops', HMI_URL), { headers: { Authorization: 'Bearer ' + OPERATOR_TOKEN } })).json();
  const sent = [];
  let answer = null;
  await page.setRequestInterception(true);
  page.on('request', (req) => {
    const path = new URL(req.url()).pathname;
    const json = (status, body) => req.respond({ status, contentType: 'application/json', body: JSON.stringify(body) });
    if (req.method() === 'GET' && path === '/api/v1/loops') return json(200, { ...loops, user: { name: 'carol', role: 'engineer' } });
    if (req.method() === 'POST' && path === '/api/v1/loops/R1/tune') {
      sent.push(JSON.parse(req.postData()));
      return json(answer.status, answer.body);
    }
    return req.continue();
  });
  const errors = [];
  await signIn(page, OPERATOR_TOKEN, errors);
  await page.waitForSelector('#tune:not([hidden])', { timeout: 5000 }).catch(() => {});
  const form = await page.evaluate(() => {
    const $ = (id) => document.getElementById(id);
    const c = window.hmi.controllers.find((x) => x.id === $('tune-controller').value);
    return { shown: !$('tune').hidden && $('tune').getClientRects().length > 0, user: $('user').textContent,
      controllers: [...$('tune-controller').options].map((o) => o.value), parameters: [...$('tune-parameter').options].map((o) => o.value),
      value: $('tune-value').value, current: c && c.parameters[$('tune-parameter').value], expected: c && Object.keys(c.parameters) };
  });
  check('engineer (answers by the test): the tune form is shown, with every controller and its parameters',
    form.shown && form.user === 'carol (engineer)' && ['hybrid', 'pid'].every((id) => form.controllers.includes(id)) &&
    JSON.stringify(form.parameters) === JSON.stringify(form.expected) && form.parameters.length > 0 && Number(form.value) === form.current,
    JSON.stringify(form));

  await page.select('#tune-controller', 'pid');
  await page.select('#tune-parameter', 'ki');
  const pidKi = await page.$eval('#tune-value', (e) => e.value);
  const current = await page.evaluate(() => window.hmi.controllers.find((c) => c.id === 'pid').parameters.ki);
  check('engineer: choosing a controller and a parameter shows its value', Number(pidKi) === current, `${pidKi} vs ${current}`);

  const bound = 'ki = 50 1/min makes the linearised loop unstable (closed-loop pole at +0.31 1/min): the stability bound is ki <= 4.12 1/min; --force applies it anyway';
  answer = { status: 409, body: { ok: false, status: 409, error: bound } };
  await setValue(page, '#tune-value', '50');
  let r = await submitTune(page);
  check('engineer: a refused tuning shows the 409\'s error verbatim, and the request is the contract\'s',
    r.shown === `tune pid ki=50 refused (409): ${bound}` &&
    JSON.stringify(sent.at(-1)) === JSON.stringify({ controller: 'pid', parameters: { ki: 50 }, force: false }),
    JSON.stringify({ r, sent: sent.at(-1) }));
  await shootSide(page, '-tune-answered');

  const bad = "parameters.ki: 'fast' is not a number";
  answer = { status: 400, body: { ok: false, status: 400, error: bad } };
  await setValue(page, '#tune-value', 'fast');
  r = await submitTune(page);
  check('engineer: a 400 shows the error naming the field verbatim (a word is sent as a string)',
    r.shown.endsWith(`refused (400): ${bad}`) && sent.at(-1).parameters.ki === 'fast', JSON.stringify({ r, sent: sent.at(-1) }));

  await setValue(page, '#tune-value', '50');
  const before = sent.length;
  r = await submitTune(page, { force: true, confirm: false });
  check('engineer: force asks first, and Cancel sends nothing',
    r.asked === 'tune pid ki=50 (forced)' && sent.length === before && /not sent \(force not confirmed\)/.test(r.shown), JSON.stringify(r));

  answer = { status: 200, body: { ok: true, status: 200, message: 'pid: ki 0.95 -> 50 (forced, unstable on the linearised loop)' } };
  await page.$eval('#tune-force', (e) => { e.checked = false; });
  r = await submitTune(page, { force: true, confirm: true });
  check('engineer: a confirmed force is sent with force true, its answer shown, and force is cleared',
    sent.length === before + 1 && sent.at(-1).force === true && r.shown === `tune pid ki=50 (forced): ${answer.body.message}` &&
    !(await page.$eval('#tune-force', (e) => e.checked)), JSON.stringify({ r, sent: sent.at(-1) }));
  check('engineer: no console error (but the refusals\' own "Failed to load resource")', unexpected(errors).length === 0, errors.join('\n'));
  await context.close();
}

// The same form against the real server, as the engineer carol (hmi_loop.py's users file).
async function tuneOnServer(browser) {
  const who = await fetch(new URL('api/v1/loops', HMI_URL), { headers: { Authorization: 'Bearer ' + ENGINEER_TOKEN } })
    .then((r) => r.json()).catch((e) => ({ error: String(e) }));
  check('/api/v1/loops names carol as an engineer', who.user && who.user.role === 'engineer', JSON.stringify(who));
  if (!who.user || who.user.role !== 'engineer') return;
  const context = await browser.createBrowserContext();
  const page = await context.newPage();
  const errors = [];
  await signIn(page, ENGINEER_TOKEN, errors);
  await page.waitForSelector('#tune:not([hidden])', { timeout: 5000 }).catch(() => {});
  await page.select('#tune-controller', 'pid');
  await page.select('#tune-parameter', 'ki');
  const ki = Number((status().controllers.find((c) => c.id === 'pid').parameters.ki * 1.05).toPrecision(4));
  await setValue(page, '#tune-value', String(ki));
  let r = await submitTune(page);
  const tuned = status().controllers.find((c) => c.id === 'pid').parameters.ki;
  check('engineer: a tuning from the page is in force in the controller (cstrctl status over DDS)',
    r.reply && r.reply.status === 200 && Math.abs(tuned - ki) < 1e-9, JSON.stringify({ r, tuned, ki }));
  await page.select('#tune-parameter', 'kp');
  await setValue(page, '#tune-value', '1000');
  r = await submitTune(page);
  check('engineer: a tuning beyond the stability bound shows the supervisor\'s 409 verbatim',
    r.reply && r.reply.status === 409 && r.shown.endsWith(`refused (409): ${r.reply.body.error}`), JSON.stringify(r));
  console.log('      shown: ' + r.shown);
  await shootSide(page, '-tune');
  const asOperator = await fetch(new URL('api/v1/loops/R1/tune', HMI_URL), { method: 'POST',
    headers: { Authorization: 'Bearer ' + OPERATOR_TOKEN, 'Content-Type': 'application/json' },
    body: JSON.stringify({ controller: 'pid', parameters: { ki }, force: false }) });
  check('an operator\'s tuning is refused (403)', asOperator.status === 403, String(asOperator.status));
  check('engineer: no console error (but the refusals\' own "Failed to load resource")', unexpected(errors).length === 0, errors.join('\n'));
  await context.close();
}

// mpc in charge (issue 26): the page draws its forecast ahead of the trend, on the trend's wall
// clock, and names it; with a law that does not predict back in charge, both go.
async function forecastOfMpc(page) {
  await page.click('button.swap[data-controller=mpc]');
  await waitText(page, 'action-result', /swap to mpc: swap to mpc applied/);
  check('Swap puts mpc in charge (cstrctl status over DDS)', status().active.id === 'mpc', await resultText(page));
  await page.waitForFunction(() => (window.hmi.forecastDrawn || { t: [] }).t.length >= 5, { timeout: 15000 }).catch(() => {});
  await new Promise((r) => setTimeout(r, 2000));  // C_B settles on the setpoint under mpc: a forecast close to it
  const g = await page.evaluate(() => {
    const d = window.hmi.data, n = d.t.length, m = Math.max(0, n - 200);
    return { f: window.hmi.forecastDrawn, forecast: window.hmi.forecast, newest_t: d.t[n - 1], newest_cb: d.c_b[n - 1],
      newest_model: d.model_time[n - 1],
      rate: (d.t[n - 1] - d.t[m]) / (d.model_time[n - 1] - d.model_time[m]),  // wall s per model min
      text: document.getElementById('forecast').textContent };
  });
  const f = g.f || { t: [], c_b: [] };
  const ascending = f.t.every((t, i) => i === 0 || t > f.t[i - 1]);
  // The horizon's points but the ones already past, a step apart. How many are past is the
  // forecast's age: up to the HMI's 0.5 s poll of the supervisor, its 10 Hz status, and a busy
  // host's lateness on top (16 of 30 left in a CI run, 4 beside an endurance run: at the tests'
  // 60x time scale a step is 50 ms), so the count is checked against the forecast itself, within
  // the two points a redraw may lag, and at least 2 must be left to show a step.
  const fc = g.forecast || { c_b: [], from: NaN, step: NaN };
  const ahead = fc.c_b.filter((v, j) => fc.from + (j + 1) * fc.step > g.newest_model).length;
  const span = f.t.length ? f.t[f.t.length - 1] - f.t[0] : 0;
  const expected = g.forecast ? (f.t.length - 1) * g.forecast.step * g.rate : NaN;
  check('mpc\'s forecast is drawn ahead of the newest sample, a prediction step apart',
    f.t.length >= 2 && Math.abs(f.t.length - ahead) <= 2 && ascending && f.t[0] > g.newest_t - 0.5 &&
      Math.abs(span - expected) < 0.05 * expected,
    JSON.stringify({ points: f.t.length, ahead, horizon: fc.c_b.length, first: f.t[0], newest: g.newest_t, span, expected,
      forecast: g.forecast }));
  check('the forecast is C_B near the newest measurement',
    f.c_b.length > 0 && f.c_b.every((v) => Number.isFinite(v) && Math.abs(v - g.newest_cb) < 0.1), JSON.stringify(f.c_b));
  check('the page names the forecast', /^mpc predicts C_B \d\.\d{4} -> \d\.\d{4} mol\/L over the next 1\.50 min/.test(g.text), g.text);
  if (SCREENSHOT) {
    const path = SCREENSHOT.replace(/(\.png)?$/, '-forecast.png');
    await page.mouse.move(VIEWPORT.width - 1, VIEWPORT.height - 1);
    await (await page.$('#trend-cb')).screenshot({ path });
    console.log('screenshot: ' + path);
  }
  await page.click('button.swap[data-controller=hybrid]');
  await waitText(page, 'action-result', /swap to hybrid: swap to hybrid applied/);
  const gone = await page.waitForFunction(() => window.hmi.forecastDrawn === null && document.getElementById('forecast').textContent === '',
    { timeout: 15000 }).then(() => true, () => false);
  check('with the hybrid back in charge no forecast is drawn or named', gone);
}

const browser = await puppeteer.launch({
  executablePath: CHROMIUM, headless: true,
  // The page is served over HTTPS; chromium trusts exactly the server's key of this run.
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
    ...(process.env.SPKI_PIN ? [`--ignore-certificate-errors-spki-list=${process.env.SPKI_PIN}`] : [])],
});
try {
  const page = await browser.newPage();
  const errors = [];
  await signIn(page, OPERATOR_TOKEN, errors);

  // The trend advances: two reads 1 s apart, and the page redraws the newest sample.
  await page.waitForFunction(() => window.hmi.data.seq.length > 10, { timeout: 10000 });
  const first = await newest(page);
  const redraws0 = await page.evaluate(() => window.hmi.redraws);
  await new Promise((r) => setTimeout(r, 1000));
  const second = await newest(page);
  const redraws = (await page.evaluate(() => window.hmi.redraws)) - redraws0;
  check('the trend is redrawn at least 10 times a second', redraws >= 10, `${redraws} redraws in 1 s`);
  check('the trend\'s newest point advances (>= 50 samples in 1 s at 100 Hz)', second - first >= 50, `${first} -> ${second}`);
  const shown = await page.$eval('#newest', (e) => e.textContent);
  check('the page shows the newest sample', /sample \d+/.test(shown) && Number(shown.match(/\d+/)[0]) >= first, shown);
  check('the page loads with no console error', errors.length === 0, errors.join('\n'));
  check('the standby (hybrid) has a Swap button, the active pid none',
    (await page.$('button.swap[data-controller=hybrid]')) !== null && (await page.$('button.swap[data-controller=pid]')) === null);

  // Swap: the hybrid in charge, as the supervisor and the plant report over DDS.
  await page.click('button.swap[data-controller=hybrid]');
  await page.waitForFunction(() => /swap to hybrid: swap to hybrid applied/.test(document.getElementById('action-result').textContent),
    { timeout: 15000 }).catch(() => {});
  const afterSwap = status();
  check('Swap puts the hybrid in charge (cstrctl status over DDS)',
    afterSwap.active.id === 'hybrid' && afterSwap.plant.applied_controller === 'hybrid',
    JSON.stringify({ active: afterSwap.active, applied: afterSwap.plant.applied_controller, page: await resultText(page) }));

  // A setpoint step through the page: in force in the plant (per cstrctl), and on the trend.
  await page.type('#setpoint', '1.2');
  await page.click('#setpoint-form button');
  await page.waitForFunction(() => /setpoint C_B = 1.2: setpoint C_B = 1.2 mol\/L in force/.test(document.getElementById('action-result').textContent),
    { timeout: 15000 }).catch(() => {});
  check('a setpoint step from the page is in force in the plant (cstrctl status over DDS)',
    Math.abs(status().plant.setpoint - 1.2) < 1e-9, await resultText(page));

  // A C_Af "step" to the feed in force (10 mol/L) from the page: a third mark within seconds of the
  // swap and the setpoint, so that their labels would collide at the 5-minute window.
  await page.type('#caf', '10');
  await page.click('#caf-form button');
  await waitText(page, 'action-result', /C_Af = 10: /);
  // And three more from cstrctl at once: marks a fraction of a second apart, more than the rows.
  // A request overtaken by the next one is refused as superseded: that is the supervisor's rule
  // (only the newest C_Af can show in the plant), and its event is a mark all the same. Each
  // secured cstrctl authenticates first, three at once: 30 s, not the default 5 s, to find the
  // supervisor. The kill after 80 s lies beyond cstrctl's own limit for a call stuck inside Fast
  // DDS (twice --timeout + 15 s, StuckGuard), so a failure shows cstrctl's own message.
  const disturbOnce = () => new Promise((resolve) => execFile(CSTRCTL, [...CSTRCTL_ARGS, '--timeout', '30', 'disturb', '--caf', '10'],
    { timeout: 80000 }, (e, out, err) => resolve({ ok: !e || /superseded/.test(err),
      text: e ? `exit ${e.code}, signal ${e.signal}, stdout ${out.trim()}, stderr ${err.trim()}` : err })));
  // In two fresh-clone CI runs one of the three was killed at its limit without a word (a secured
  // participant that never finished; docs/reliability.md, "A key exchange that never completes"):
  // a failed one is tried once more, as an operator would, and says so; the second must succeed.
  const disturb = async () => {
    let r = await disturbOnce();
    if (!r.ok) {
      console.log(`cstrctl disturb --caf 10: the first try failed (${r.text}); once more`);
      r = await disturbOnce();
    }
    return check('cstrctl disturb --caf 10 (one of three at once): done or superseded', r.ok, r.text);
  };
  await Promise.all([disturb(), disturb(), disturb()]);
  await page.waitForFunction(() => (window.hmi.markLines || []).length >= 6, { timeout: 10000 }).catch(() => {});
  await new Promise((r) => setTimeout(r, 300));
  checkGeometry(await geometry(page), '5 min window');
  check('the tune form is hidden for an operator when /loops names no engineer',
    await tuneHidden(page));
  await new Promise((r) => setTimeout(r, 3000));  // for the screenshot: C_B on its way to 1.2

  // An unreachable setpoint: the supervisor's reason, verbatim.
  await page.$eval('#setpoint', (e) => { e.value = ''; });
  await page.type('#setpoint', '1.5');
  await page.click('#setpoint-form button');
  await page.waitForFunction(() => /refused/.test(document.getElementById('action-result').textContent), { timeout: 15000 })
    .catch(() => {});
  const refusal = await resultText(page);
  const reply = await page.evaluate(() => window.hmi.lastAction);
  check('an unreachable setpoint shows the refusal verbatim (422)',
    reply && reply.status === 422 && refusal.includes(reply.body.error) &&
    /setpoint C_B = 1.5 mol\/L is unreachable at C_Af = .* allowed: \[/.test(refusal), refusal);

  // The event log names the operator: the supervisor's record of her swap, through this HMI.
  const logged = await page.waitForFunction(
    () => [...document.querySelectorAll('#events tbody tr')].some((r) => /swap\.applied.*swap to hybrid.*by alice via cstr-hmi/.test(r.textContent)),
    { timeout: 10000 }).then(() => true, () => false);
  check('the operator\'s swap is in the page\'s event log with the user\'s name', logged);
  await page.type('#event-filter', 'swap.');
  const filtered = await page.$$eval('#events tbody tr', (rows) => rows.map((r) => r.textContent));
  check('the event log filters', filtered.length >= 1 && filtered.every((t) => t.includes('swap.')), filtered.join('\n'));
  await page.$eval('#event-filter', (e) => { e.value = ''; e.dispatchEvent(new Event('input')); });

  // Three fresh marks for the 1-minute window, from the page's own form (its participant is up,
  // so nothing waits on a key exchange): the marks above can be more than a minute old by now, as
  // in a CI run where one cstrctl needed its second try, 75 s later, and only 1 mark was left.
  for (let i = 0; i < 3; i++) await page.click('#caf-form button');
  await page.$eval('#window', (e) => { e.value = '60'; e.dispatchEvent(new Event('change')); });
  await page.waitForFunction(() => (window.hmi.markLines || []).length >= 3, { timeout: 15000 }).catch(() => {});
  await new Promise((r) => setTimeout(r, 300));
  checkGeometry(await geometry(page), '1 min window');
  if (SCREENSHOT) {
    await page.mouse.move(VIEWPORT.width - 1, VIEWPORT.height - 1);  // no cursor line on the trend
    // At 1280 px wide: the view an operator's screen gives (the whole page's height).
    await page.screenshot({ path: SCREENSHOT, fullPage: true });
    console.log('screenshot: ' + SCREENSHOT);
    const top = SCREENSHOT.replace(/(\.png)?$/, '-1280x800.png');
    await page.screenshot({ path: top });  // the first screen only, as the operator sees it
    console.log('screenshot: ' + top);
    console.log('marks: ' + JSON.stringify(await page.evaluate(() => window.hmi.markLines)));
  }

  // A viewer, in a separate browser context (its own session storage): Swap is refused.
  const viewerContext = await browser.createBrowserContext();
  const vpage = await viewerContext.newPage();
  await signIn(vpage, VIEWER_TOKEN, []);
  await vpage.waitForSelector('button.swap[data-controller=pid]', { timeout: 10000 });
  await vpage.click('button.swap[data-controller=pid]');
  await vpage.waitForFunction(() => /refused/.test(document.getElementById('action-result').textContent), { timeout: 10000 })
    .catch(() => {});
  const vtext = await resultText(vpage);
  check('a viewer\'s Swap is refused (403)', /refused \(403\): user 'bob' is a viewer/.test(vtext), vtext);
  check('the tune form is hidden for a viewer', await tuneHidden(vpage));
  await new Promise((r) => setTimeout(r, 1000));
  const afterViewer = status();
  check('a viewer\'s Swap changes nothing (cstrctl status over DDS)',
    afterViewer.active.id === 'hybrid' && afterViewer.plant.applied_controller === 'hybrid', JSON.stringify(afterViewer.active));
  await viewerContext.close();

  // A step that throws (e.g. a page without the form) is one failure, and the others still run.
  await tuneWithAnsweredServer(browser).catch((e) => check('engineer (answers by the test): the steps ran', false, e.stack));
  await tuneOnServer(browser).catch((e) => check('engineer: the steps against the server ran', false, e.stack));
  await forecastOfMpc(page).catch((e) => check('mpc\'s forecast: the steps ran', false, e.stack));

  // The review panel: Load draws the recorded samples (the reply's count) into its chart.
  const rpage = await browser.newPage();
  const rerrors = [];
  await signIn(rpage, OPERATOR_TOKEN, rerrors, REVIEW_URL);
  await rpage.type('#review-from', '+0.5');
  await rpage.click('#review-form button');
  await rpage.waitForFunction(() => /samples/.test(document.getElementById('review-result').textContent), { timeout: 10000 })
    .catch(() => {});
  const review = await rpage.evaluate(() => ({ n: window.hmi.review.t.length, c_b: window.hmi.review.c_b.slice(-1)[0],
    text: document.getElementById('review-result').textContent }));
  const m = review.text.match(/: (\d+) samples/);
  check('the review panel draws the recorded samples from --historian-db',
    m && Number(m[1]) === review.n && review.n >= 50 && review.c_b > 0 && rerrors.length === 0,
    JSON.stringify({ review, rerrors }));
  await rpage.$eval('#review-from', (e) => { e.value = 'yesterday'; });
  await rpage.click('#review-form button');
  await rpage.waitForFunction(() => /not understood/.test(document.getElementById('review-result').textContent), { timeout: 10000 })
    .catch(() => {});
  const bad = await rpage.$eval('#review-result', (e) => e.textContent);
  check('a bad review window shows the 400 naming the field', /^from: time 'yesterday' is not understood/.test(bad), bad);
} finally {
  await browser.close();
}
console.log(`${failures.length} failure(s)`);
process.exit(failures.length ? 1 : 0);
