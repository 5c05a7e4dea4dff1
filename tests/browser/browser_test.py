#!/usr/bin/env python3
"""Real-browser test of gaintune serve's web page (CTest: browser_page).

Usage: python3 tests/browser/browser_test.py BUILD_DIR SOURCE_DIR

Starts `BUILD_DIR/gaintune serve` on a free port and Debian's chromium headless, and drives the page
through the Chrome DevTools Protocol (its websocket; module `websocket` from python3-websocket):

1. no token: picks problems/kubota-m110x.json in the page's file input (DOM.setFileInputFiles),
   command tune, clicks Submit (a mouse event at the button), waits until the job view says
   succeeded, then checks the rendered page: every design of the problem in the designs table with
   the objective of GET /api/v1/jobs/ID/result (to the printed precision), both charts drawn
   (non-blank canvases), result.json in the downloads, and a click on it saves the same bytes.
2. a server with --token-file: the page says it needs a token (and stops polling), a token typed
   into #token loads the job list, the job opens and a download (fetched with the token) arrives.

Screenshots in BUILD_DIR/browser/: kubota-m110x.png (the job view down to the response chart),
kubota-m110x-full.png (the whole page), token-needed.png, token.png; failure-*.png on a failure.
Exit 0 pass, 1 failure, 77 skip (no chromium or no websocket module).
"""
import base64
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
import urllib.error
import urllib.request

SKIP = 77
CHROMIUM = '/usr/bin/chromium'
JOB_TIMEOUT_S = 300
STEP_TIMEOUT_S = 30

try:
    import websocket  # python3-websocket
except ImportError:
    # The Debian package installs into the system Python's dist-packages; a python3 from elsewhere
    # (pyenv) can still use it (it is pure Python).
    sys.path.append('/usr/lib/python3/dist-packages')
    try:
        import websocket
    except ImportError:
        websocket = None



def file_tail(path, n=30):
    """The last n lines of a log file ('' when it cannot be read)."""
    try:
        with open(path, 'rb') as f:
            return b''.join(f.readlines()[-n:]).decode(errors='replace')
    except OSError:
        return ''

class Failure(Exception):
    pass


def log(msg):
    print('browser_test: ' + msg, flush=True)


def wait_for(what, probe, timeout_s, interval_s=0.2):
    """Calls probe() until it returns a true value (returned); Failure after timeout_s."""
    deadline = time.monotonic() + timeout_s
    last = None
    while True:
        last = probe()
        if last:
            return last
        if time.monotonic() > deadline:
            raise Failure('timed out after %.0f s waiting for %s' % (timeout_s, what))
        time.sleep(interval_s)


# ---- the server -------------------------------------------------------------------------------
class Server:
    def __init__(self, binary, workdir, token=None):
        self.data = os.path.join(workdir, 'data')
        os.mkdir(self.data)
        self.log_path = os.path.join(workdir, 'server.log')
        self.token = token
        args = [binary, 'serve', '--listen', '127.0.0.1:0', '--data', self.data, '--workers', '2']
        if token:
            token_file = os.path.join(workdir, 'token')
            with open(token_file, 'w') as f:
                f.write(token + '\n')
            args += ['--token-file', token_file]
        self.log_file = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=self.log_file, stderr=self.log_file)
        try:
            self.wait_ready()
        except BaseException:
            print(self.log_tail(), file=sys.stderr)
            self.stop()
            raise
        log('server %s (data %s%s)' % (self.url, self.data, ', token' if token else ''))

    def wait_ready(self):
        # The line src/service/http_server.cc logs: "gaintune serve: listening on http://127.0.0.1:PORT (data ...".
        pattern = re.compile(rb'listening on http://127\.0\.0\.1:(\d+)')

        def bound():
            if self.proc.poll() is not None:
                raise Failure('gaintune serve exited with %s:\n%s' % (self.proc.returncode, self.log_tail()))
            with open(self.log_path, 'rb') as f:
                m = pattern.search(f.read())
            return m and int(m.group(1))
        self.port = wait_for('gaintune serve to print its port', bound, STEP_TIMEOUT_S)
        self.url = 'http://127.0.0.1:%d' % self.port

        def healthy():
            try:
                return self.get('/healthz', auth=False)[0] == 200
            except (urllib.error.URLError, OSError):
                return False
        wait_for('/healthz of ' + self.url, healthy, STEP_TIMEOUT_S)

    def request(self, method, path, body=None, auth=True):
        headers = {}
        if auth and self.token:
            headers['Authorization'] = 'Bearer ' + self.token
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers['Content-Type'] = 'application/json'
        rq = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(rq, timeout=STEP_TIMEOUT_S) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    def get(self, path, auth=True):
        return self.request('GET', path, auth=auth)

    def json(self, method, path, body=None):
        status, data = self.request(method, path, body)
        if status // 100 != 2:
            raise Failure('%s %s: %d %s' % (method, path, status, data[:300]))
        return json.loads(data)

    def log_tail(self, n=30):
        return file_tail(self.log_path, n)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log_file.close()


# ---- the browser ------------------------------------------------------------------------------
def live_processes(session, marker):
    """Pids of the live (not zombie) processes of a session, or whose command line holds marker."""
    found = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open('/proc/%s/stat' % pid) as f:
                fields = f.read().rsplit(')', 1)[1].split()
            with open('/proc/%s/cmdline' % pid, 'rb') as f:
                cmdline = f.read()
        except OSError:
            continue
        if fields[0] != 'Z' and (int(fields[3]) == session or marker.encode() in cmdline):
            found.append(int(pid))
    return found


class Browser:
    def __init__(self, workdir):
        self.workdir = workdir
        self.profile = os.path.join(workdir, 'profile')
        os.mkdir(self.profile)
        self.log_path = os.path.join(workdir, 'chromium.log')
        self.log_file = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(
            [CHROMIUM, '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
             '--disable-background-networking', '--disable-component-update', '--disable-sync',
             '--user-data-dir=' + self.profile, '--remote-debugging-port=0', '--window-size=1400,1800',
             'about:blank'],
            stdin=subprocess.DEVNULL, stdout=self.log_file, stderr=self.log_file,
            # Its config and cache (the crash handler's database too) in the temp dir, not in ~.
            env=dict(os.environ, XDG_CONFIG_HOME=os.path.join(workdir, 'config'),
                     XDG_CACHE_HOME=os.path.join(workdir, 'cache')),
            start_new_session=True)  # its own session and group: stop() ends the renderers with it
        self.ws = None
        self.next_id = 0
        self.events = []
        self.exceptions = []
        try:
            self.connect()
        except BaseException:
            print(self.log_tail(), file=sys.stderr)
            self.stop()
            raise

    def connect(self):
        port_file = os.path.join(self.profile, 'DevToolsActivePort')

        def port():
            if self.proc.poll() is not None:
                raise Failure('chromium exited with %s:\n%s' % (self.proc.returncode, self.log_tail()))
            try:
                with open(port_file) as f:
                    lines = f.read().split('\n')
            except OSError:
                return None
            return len(lines) >= 2 and lines[0].strip().isdigit() and int(lines[0])
        self.port = wait_for('chromium to write DevToolsActivePort', port, STEP_TIMEOUT_S)

        def page_target():
            with urllib.request.urlopen('http://127.0.0.1:%d/json/list' % self.port, timeout=10) as r:
                pages = [t for t in json.load(r) if t.get('type') == 'page']
            return pages and pages[0]
        target = wait_for('chromium\'s page target', page_target, STEP_TIMEOUT_S)
        # No Origin header: chromium refuses DevTools websockets from origins it was not told of.
        self.ws = websocket.create_connection(target['webSocketDebuggerUrl'], timeout=STEP_TIMEOUT_S,
                                              suppress_origin=True)
        for domain in ('Page', 'Runtime', 'DOM'):
            self.call(domain + '.enable')
        log('chromium pid %d, DevTools port %d' % (self.proc.pid, self.port))

    def call(self, method, timeout_s=STEP_TIMEOUT_S, **params):
        self.next_id += 1
        my_id = self.next_id
        self.ws.send(json.dumps({'id': my_id, 'method': method, 'params': params}))
        deadline = time.monotonic() + timeout_s
        while True:
            self.ws.settimeout(max(0.1, deadline - time.monotonic()))
            try:
                msg = json.loads(self.ws.recv())
            except websocket.WebSocketTimeoutException:
                raise Failure('DevTools %s: no answer within %.0f s' % (method, timeout_s))
            if msg.get('id') == my_id:
                if 'error' in msg:
                    raise Failure('DevTools %s: %s' % (method, msg['error']))
                return msg.get('result', {})
            if 'method' in msg:
                self.on_event(msg)

    def on_event(self, msg):
        self.events.append(msg)
        if msg['method'] == 'Runtime.exceptionThrown':
            d = msg['params']['exceptionDetails']
            self.exceptions.append((d.get('exception') or {}).get('description') or d.get('text'))
        elif msg['method'] == 'Runtime.consoleAPICalled' and msg['params'].get('type') == 'error':
            self.exceptions.append('console.error: ' + ' '.join(
                str(a.get('value', a.get('description', ''))) for a in msg['params'].get('args', [])))

    def eval(self, expression, timeout_s=STEP_TIMEOUT_S):
        """The value of a JavaScript expression in the page (a promise is awaited)."""
        r = self.call('Runtime.evaluate', timeout_s=timeout_s, expression=expression, returnByValue=True,
                      awaitPromise=True, userGesture=False)
        if 'exceptionDetails' in r:
            d = r['exceptionDetails']
            raise Failure('JavaScript %r threw: %s' % (expression[:120], (d.get('exception') or {}).get('description') or d.get('text')))
        return r['result'].get('value')

    def object_id(self, selector):
        r = self.call('Runtime.evaluate', expression='document.querySelector(%s)' % json.dumps(selector))
        obj = r.get('result', {})
        if obj.get('subtype') == 'null' or 'objectId' not in obj:
            raise Failure('the page has no ' + selector)
        return obj['objectId']

    def wait(self, what, expression, timeout_s=STEP_TIMEOUT_S):
        """Polls a JavaScript expression until it is truthy; returns its value."""
        return wait_for(what, lambda: self.eval(expression), timeout_s, interval_s=0.25)

    def navigate(self, url):
        self.call('Page.navigate', url=url)
        self.wait('the page at ' + url, 'location.href.startsWith(%s) && document.readyState === "complete" && '
                  '!!document.getElementById("submit-form")' % json.dumps(url))

    def click(self, selector):
        """A real mouse click (Input.dispatchMouseEvent) at the middle of the element."""
        box = self.eval('''(() => { const e = document.querySelector(%s); if (!e) return null;
            e.scrollIntoView({block: 'center'}); const r = e.getBoundingClientRect();
            return {x: r.left + r.width / 2, y: r.top + r.height / 2, w: r.width, h: r.height}; })()''' % json.dumps(selector))
        if not box or box['w'] <= 0 or box['h'] <= 0:
            raise Failure('cannot click %s: %s' % (selector, 'not on the page' if not box else 'not visible'))
        for kind in ('mouseMoved', 'mousePressed', 'mouseReleased'):
            self.call('Input.dispatchMouseEvent', type=kind, x=box['x'], y=box['y'], button='left',
                      clickCount=0 if kind == 'mouseMoved' else 1)

    def screenshot(self, path, down_to=None):
        """The page from its top to the bottom of the element down_to (default: the whole page)."""
        m = self.call('Page.getLayoutMetrics')
        size = m.get('cssContentSize') or m['contentSize']
        height = size['height']
        if down_to:
            bottom = self.eval('(() => { const e = document.querySelector(%s); '
                               'return e ? e.getBoundingClientRect().bottom + window.scrollY : null; })()' % json.dumps(down_to))
            if bottom:
                height = min(height, bottom + 16)
        r = self.call('Page.captureScreenshot', format='png', captureBeyondViewport=True,
                      clip={'x': 0, 'y': 0, 'width': size['width'], 'height': height, 'scale': 1})
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, 'wb') as f:
            f.write(base64.b64decode(r['data']))
        log('screenshot ' + path)

    def log_tail(self, n=30):
        return file_tail(self.log_path, n)

    def stop(self):
        try:
            if self.ws:
                self.ws.close()
        except Exception:
            pass
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        # Renderers etc. of the group that outlived the main process, and the crash handlers (their
        # own sessions; their command line names our XDG_CONFIG_HOME): all gone before we return.
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + 15
        while True:
            left = live_processes(self.proc.pid, self.workdir)
            if not left:
                break
            if time.monotonic() > deadline:
                log('WARNING: chromium processes left: %s' % left)
                break
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.1)
        self.log_file.close()


# ---- checks of the rendered page ----------------------------------------------------------------
JOB_STATUS = 'document.getElementById("job-status").textContent'


def wait_job_finished(browser, job_id_expr_ok, timeout_s):
    status = browser.wait('the job view to show a finished status',
                          '(() => { const s = %s; return %s && ["succeeded", "failed", "cancelled"].includes(s) && s; })()'
                          % (JOB_STATUS, job_id_expr_ok), timeout_s)
    if status != 'succeeded':
        raise Failure('the job view shows status %s: %s' % (
            status, browser.eval('document.getElementById("job-error").textContent')))
    # The result panel is filled after the status: wait until the downloads are listed.
    browser.wait('the result panel with its downloads',
                 '!document.getElementById("result-panel").hidden && '
                 'document.querySelectorAll("#downloads a").length > 0')


def significant_digits(text):
    mantissa = re.split('[eE]', text)[0].lstrip('+-').replace('.', '').lstrip('0')
    return max(1, len(mantissa))


def check_designs(browser, server, job_id, problem_designs):
    rows = browser.eval('''[...document.querySelectorAll('#designs-table tbody tr')].filter((tr) => tr.querySelector('td.design-name'))
        .map((tr) => ({name: tr.querySelector('td.design-name').textContent, objective: tr.querySelector('td.objective').textContent}))''')
    if not rows:
        raise Failure('the designs table on the page is empty')
    shown = [r['name'] for r in rows]
    if sorted(shown) != sorted(problem_designs):
        raise Failure('the designs table lists %s; the problem\'s designs are %s' % (shown, problem_designs))
    result = server.json('GET', '/api/v1/jobs/%s/result' % job_id)
    api = {d['name']: (d.get('requirements') or {}).get('objective') for d in result['designs']}
    for r in rows:
        text = r['objective'].strip()
        try:
            page_value = float(text)
        except ValueError:
            raise Failure('design %s: the objective on the page is %r, not a number' % (r['name'], text))
        want = api.get(r['name'])
        if not isinstance(want, (int, float)):
            raise Failure('design %s: the result has no numeric objective (%r)' % (r['name'], want))
        digits = significant_digits(text)
        rounded = float('%.*e' % (digits - 1, want))
        if rounded != page_value:
            raise Failure('design %s: the page shows objective %s, the result says %r (%s to %d digits)'
                          % (r['name'], text, want, rounded, digits))
    log('designs table: ' + ', '.join('%s %s' % (r['name'], r['objective']) for r in rows))


CANVAS_INFO = '''((id) => { const c = document.getElementById(id); if (!c) return null;
    const r = c.getBoundingClientRect(); const chart = window.Chart && Chart.getChart(c);
    let drawn = 0;
    if (c.width > 0 && c.height > 0) {
      const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      for (let i = 3; i < px.length; i += 4) if (px[i] !== 0) drawn++;
    }
    return {w: r.width, h: r.height, cw: c.width, ch: c.height, drawn,
            datasets: chart ? chart.data.datasets.length : -1,
            points: chart ? chart.data.datasets.reduce((n, d) => n + d.data.length, 0) : 0}; })'''


def check_chart(browser, canvas_id, min_datasets):
    info = browser.wait('the chart #%s drawn' % canvas_id,
                        '(() => { const i = %s(%s); return i && i.datasets >= %d && i.points > 0 && i.drawn > 0 && i; })()'
                        % (CANVAS_INFO, json.dumps(canvas_id), min_datasets))
    if not (info['w'] > 0 and info['h'] > 0 and info['cw'] > 0 and info['ch'] > 0):
        raise Failure('the chart #%s has no size: %s' % (canvas_id, info))
    log('chart #%s: %dx%d px, %d datasets, %d points, %d painted pixels'
        % (canvas_id, info['w'], info['h'], info['datasets'], info['points'], info['drawn']))


def check_download(browser, server, job_id, download_dir, name='result.json'):
    """Clicks the page's link of `name` and waits until the browser saved the artifact's bytes."""
    selector = '#downloads a[download="%s"]' % name
    if not browser.eval('!!document.querySelector(%s)' % json.dumps(selector)):
        raise Failure('the Downloads list has no %s: %s' % (
            name, browser.eval('document.getElementById("downloads").textContent')))
    status, want = server.get('/api/v1/jobs/%s/artifacts/%s' % (job_id, name))
    if status != 200:
        raise Failure('GET artifact %s: %d' % (name, status))
    target = os.path.join(download_dir, name)
    if os.path.exists(target):
        os.remove(target)
    browser.click(selector)

    def arrived():
        message = browser.eval('document.getElementById("downloads-message").textContent')
        if message:
            raise Failure('the page says about the download: ' + message)
        if not os.path.exists(target) or any(f.endswith('.crdownload') for f in os.listdir(download_dir)):
            return False
        with open(target, 'rb') as f:
            return f.read() == want
    wait_for('%s to arrive in %s with the bytes of the API\'s artifact' % (name, download_dir), arrived, STEP_TIMEOUT_S)
    log('download of %s arrived (%d bytes, the same as the API\'s)' % (name, len(want)))


def set_download_folder(browser, folder):
    try:
        browser.call('Browser.setDownloadBehavior', behavior='allow', downloadPath=folder)
    except Failure:
        browser.call('Page.setDownloadBehavior', behavior='allow', downloadPath=folder)


# ---- the two cases ----------------------------------------------------------------------------
def case_tune(browser, binary, source, out_dir, tmp):
    problem_path = os.path.join(source, 'problems', 'kubota-m110x.json')
    with open(problem_path) as f:
        problem_designs = [d['name'] for d in json.load(f)['designs']]
    server = Server(binary, os.path.join(tmp, 'server-open'))
    try:
        browser.navigate(server.url + '/')
        browser.wait('the (empty) job list to load without an error',
                     'document.getElementById("jobs-message").textContent === "" && '
                     'document.getElementById("auth-message").hidden')
        # The file picker: the shipped-problem select stays empty, the file input gets the file.
        browser.eval('document.getElementById("shipped").value = ""')
        browser.call('DOM.setFileInputFiles', files=[problem_path], objectId=browser.object_id('#problem-file'))
        browser.wait('the file input to hold kubota-m110x.json',
                     'document.getElementById("problem-file").files.length === 1 && '
                     'document.getElementById("problem-file").files[0].name === "kubota-m110x.json"')
        browser.eval('(() => { const c = document.getElementById("command"); c.value = "tune"; '
                     'c.dispatchEvent(new Event("change", {bubbles: true})); return c.value; })()')
        started = time.monotonic()
        browser.click('#submit-button')
        job_id = browser.wait('the page to open the submitted job',
                              '(() => { const m = document.getElementById("submit-message").textContent; '
                              'if (m) return "ERROR: " + m; '
                              'return !document.getElementById("job-panel").hidden && document.getElementById("job-id").textContent; })()')
        if job_id.startswith('ERROR: '):
            raise Failure('the page refused the submit: ' + job_id[7:])
        job = server.json('GET', '/api/v1/jobs/' + job_id)
        if job.get('command') != 'tune':
            raise Failure('the submitted job %s is a %s, not a tune' % (job_id, job.get('command')))
        log('submitted through the page: job %s' % job_id)
        wait_job_finished(browser, 'document.getElementById("job-id").textContent === %s' % json.dumps(job_id),
                          JOB_TIMEOUT_S)
        log('job %s succeeded on the page after %.1f s' % (job_id, time.monotonic() - started))
        check_designs(browser, server, job_id, problem_designs)
        check_chart(browser, 'convergence-chart', 1)
        check_chart(browser, 'response-chart', len(problem_designs))  # a line per design
        browser.wait('the job row in the job list',
                     '!!document.querySelector(%s)' % json.dumps('#jobs-table tbody tr[data-id="%s"]' % job_id))
        # The designs, both charts (to the response chart's bottom); and the whole page (the downloads).
        browser.screenshot(os.path.join(out_dir, 'kubota-m110x.png'), down_to='#response-chart')
        browser.screenshot(os.path.join(out_dir, 'kubota-m110x-full.png'))
        downloads = os.path.join(tmp, 'downloads-open')
        os.mkdir(downloads)
        set_download_folder(browser, downloads)
        check_download(browser, server, job_id, downloads)
    except Exception:
        save_failure(browser, out_dir, 'tune', server)
        raise
    finally:
        server.stop()


def case_token(browser, binary, source, out_dir, tmp):
    token = 'browser-test-token-0123456789'
    server = Server(binary, os.path.join(tmp, 'server-token'), token=token)
    try:
        # A quick job to list (submitted with the token through the API, not the page).
        with open(os.path.join(source, 'problems', 'kubota-m110x.json')) as f:
            text = f.read()
        job = server.json('POST', '/api/v1/jobs', {'command': 'simulate', 'problem_file': 'kubota-m110x.json',
                                                  'problem': text, 'designs': ['lqr', 'passive']})
        job_id = job['id']
        if server.get('/api/v1/jobs', auth=False)[0] != 401:
            raise Failure('the token server answers /api/v1/jobs without a token')
        browser.navigate(server.url + '/')
        message = browser.wait('the page to say that it needs a token',
                               '(() => { const m = document.getElementById("auth-message"); '
                               'return !m.hidden && m.getBoundingClientRect().height > 0 && m.textContent; })()')
        if 'needs a token' not in message or 'enter it above' not in message:
            raise Failure('the auth message says %r' % message)
        if browser.eval('document.querySelectorAll("#jobs-table tbody tr").length') != 0:
            raise Failure('the job list shows rows without the token')
        log('before the token the page says: ' + message)
        # The page stops polling on a 401: count its API requests over two poll periods (3 s each).
        count = '(performance.getEntriesByType("resource").filter((e) => e.name.includes("/api/")).length)'
        before = browser.eval(count)
        time.sleep(7)
        after = browser.eval(count)
        if after - before > 1:
            raise Failure('the page keeps polling after a 401: %d API requests in 7 s' % (after - before))
        browser.screenshot(os.path.join(out_dir, 'token-needed.png'), down_to='#jobs-panel')
        # Type the token (key events into the focused field), then the change event.
        browser.eval('document.getElementById("token").focus()')
        browser.call('Input.insertText', text=token)
        browser.eval('(() => { const t = document.getElementById("token"); '
                     't.dispatchEvent(new Event("change", {bubbles: true})); return t.value.length; })()')
        row = '#jobs-table tbody tr[data-id="%s"]' % job_id
        browser.wait('the job list to load with the token', '!!document.querySelector(%s)' % json.dumps(row))
        if not browser.eval('document.getElementById("auth-message").hidden'):
            raise Failure('the auth message is still shown after the token: ' +
                          browser.eval('document.getElementById("auth-message").textContent'))
        browser.click(row)
        wait_job_finished(browser, 'document.getElementById("job-id").textContent === %s' % json.dumps(job_id),
                          JOB_TIMEOUT_S)
        shown = browser.eval('[...document.querySelectorAll("#designs-table td.design-name")].map((e) => e.textContent)')
        if sorted(shown) != ['lqr', 'passive']:
            raise Failure('the token job\'s designs table lists %s' % shown)
        downloads = os.path.join(tmp, 'downloads-token')
        os.mkdir(downloads)
        set_download_folder(browser, downloads)
        check_download(browser, server, job_id, downloads, name='simulation.json')  # a simulate job's document
        browser.screenshot(os.path.join(out_dir, 'token.png'), down_to='#response-chart')
    except Exception:
        save_failure(browser, out_dir, 'token', server)
        raise
    finally:
        server.stop()


def save_failure(browser, out_dir, name, server):
    try:
        browser.screenshot(os.path.join(out_dir, 'failure-%s.png' % name))
    except Exception as e:  # the failure itself matters more
        log('no failure screenshot: %s' % e)
    if browser.exceptions:
        log('page errors:\n  ' + '\n  '.join(browser.exceptions))
    log('server log (last lines):\n' + server.log_tail())


def main(argv):
    if len(argv) != 3:
        print('usage: browser_test.py BUILD_DIR SOURCE_DIR', file=sys.stderr)
        return 2
    build, source = os.path.abspath(argv[1]), os.path.abspath(argv[2])
    if not os.access(CHROMIUM, os.X_OK):
        log('SKIP: no %s (apt-get install -y chromium)' % CHROMIUM)
        return SKIP
    if websocket is None:
        log('SKIP: no python module websocket (apt-get install -y python3-websocket)')
        return SKIP
    binary = os.path.join(build, 'gaintune')
    if not os.access(binary, os.X_OK):
        log('FAIL: no %s (build the target gaintune_cli)' % binary)
        return 1
    out_dir = os.path.join(build, 'browser')
    os.makedirs(out_dir, exist_ok=True)
    for old in os.listdir(out_dir):
        if old.endswith('.png'):
            os.remove(os.path.join(out_dir, old))
    # A SIGTERM (ctest's timeout, a ^C of a wrapper) still runs the clean-up below.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit('browser_test: FAIL: terminated'))
    tmp = tempfile.mkdtemp(prefix='gaintune-browser-')
    started = time.monotonic()
    browser = None
    try:
        for d in ('server-open', 'server-token', 'browser'):
            os.mkdir(os.path.join(tmp, d))
        browser = Browser(os.path.join(tmp, 'browser'))
        case_tune(browser, binary, source, out_dir, tmp)
        case_token(browser, binary, source, out_dir, tmp)
        if browser.exceptions:
            raise Failure('the page threw: ' + '; '.join(browser.exceptions))
    except Failure as e:
        log('FAIL: %s' % e)
        if browser is not None and browser.proc.poll() is not None:
            log('chromium log:\n' + browser.log_tail())
        return 1
    except Exception as e:  # a bug of the test, or a broken DevTools connection
        traceback.print_exc()
        log('FAIL: %s: %s' % (type(e).__name__, e))
        return 1
    finally:
        if browser is not None:
            browser.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    log('PASS in %.1f s (screenshots in %s)' % (time.monotonic() - started, out_dir))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
