// The participant API: JSON with the session's bearer token (no cookies).

export class Api {
  constructor(base, token) {
    this.base = base.replace(/\/$/, "");
    this.token = token;
  }

  async request(method, path, body, { keepalive = false } = {}) {
    const options = {
      method,
      headers: { Authorization: `Bearer ${this.token}`, Accept: "application/json" },
      cache: "no-store",
      credentials: "omit",
      keepalive,
    };
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
      // keepalive requests may carry at most 64 KiB; larger ones go without it.
      if (keepalive && options.body.length > 60000) options.keepalive = false;
    }
    const response = await fetch(`${this.base}/${path}`, options);
    let data = null;
    try {
      data = await response.json();
    } catch (error) {
      data = { error: "bad_response", detail: `HTTP ${response.status}` };
    }
    return { status: response.status, data };
  }

  get(path) {
    return this.request("GET", path);
  }

  post(path, body, options) {
    return this.request("POST", path, body, options);
  }
}
