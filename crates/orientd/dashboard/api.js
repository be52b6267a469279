// The dashboard's access to the daemon: the token (kept in sessionStorage,
// never in a URL), JSON requests with `Authorization: Bearer`, and the
// attitude WebSocket with the token as the `bearer.TOKEN` subprotocol.

const KEY = 'orientd.token';
export const WS_PROTOCOL = 'orientd.v1';

// A subprotocol must be an HTTP token (RFC 9110 tchar); other secrets cannot
// travel on a browser WebSocket.
const TCHARS = /^[!#$%&'*+.^_`|~0-9A-Za-z-]+$/;

export function token() {
  return sessionStorage.getItem(KEY);
}

// Stores `t` for this tab; returns an error message, or null when usable.
export function setToken(t) {
  const v = t.trim();
  if (!v) return 'the token is empty';
  if (!TCHARS.test(v)) {
    return 'this token has characters a WebSocket subprotocol cannot carry (use letters, digits and -._~ etc.)';
  }
  sessionStorage.setItem(KEY, v);
  return null;
}

export function forgetToken() {
  sessionStorage.removeItem(KEY);
}

// The daemon refused the credentials: 401 (none or unknown) or 403 (no scope).
export class AuthError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

// Any other failure, with the problem document's detail when there is one.
export class RequestError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

export async function getJson(path, signal) {
  const headers = { Accept: 'application/json' };
  const t = token();
  if (t) headers.Authorization = `Bearer ${t}`;
  let r;
  try {
    r = await fetch(path, { headers, signal, cache: 'no-store' });
  } catch (e) {
    if (e.name === 'AbortError') throw e;
    throw new RequestError(0, 'the daemon is not reachable');
  }
  if (r.ok) return r.json();
  let detail = `${r.status} ${r.statusText}`;
  try {
    const p = await r.json();
    if (p && typeof p.detail === 'string') detail = p.detail;
  } catch (_) { /* not a problem document */ }
  if (r.status === 401 || r.status === 403) throw new AuthError(r.status, detail);
  throw new RequestError(r.status, detail);
}

// The stream's attitude WebSocket (`max_hz` is the push ceiling).
export function openAttitudeSocket(id, maxHz) {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const url = `${scheme}://${location.host}/v1/streams/${encodeURIComponent(id)}/ws?max_hz=${maxHz}`;
  const protocols = [WS_PROTOCOL];
  const t = token();
  if (t) protocols.push(`bearer.${t}`);
  return new WebSocket(url, protocols);
}
