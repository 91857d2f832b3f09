// Teleop Studio headset page: streams WebXR head, controller and hand poses to the gateway, and shows the
// arm state it gets back. The message schema is in teleop_studio/operators/webxr_gateway.py.
// Plain JS, no build step: the gateway serves this file as is.
"use strict";

const CLEAR_RGB = { active: [0.1, 0.55, 0.1], hold: [0.7, 0.45, 0.0], estop: [0.7, 0.0, 0.0], offline: [0.2, 0.2, 0.2] };
const MAX_BUFFERED_BYTES = 64 * 1024; // the gateway keeps only the newest frame, so drop rather than queue

const params = new URLSearchParams(location.search);
const token = params.get("token") || "";
const requestedRole = params.get("role") === "viewer" ? "viewer" : "control";
const wsUrl = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`;

const state = {
  ws: null,
  welcomed: false,
  refused: false,
  status: null, // last {type: "status", ...} from the gateway
  session: null,
  refSpace: null,
  gl: null,
  seq: 0,
  streaming: false, // true while frames flow; flipping to false sends one pause
};

const $ = (id) => document.getElementById(id);

function connect() {
  const ws = new WebSocket(wsUrl);
  state.ws = ws;
  ws.onopen = () => ws.send(JSON.stringify({ type: "hello", token, role: requestedRole }));
  ws.onmessage = (event) => onGatewayMessage(JSON.parse(event.data));
  ws.onclose = (event) => {
    state.ws = null;
    state.welcomed = false;
    state.streaming = false;
    state.refused = event.code === 1008;
    $("connection").textContent = state.refused ? `refused: ${event.reason}` : "disconnected, retrying";
    render();
    if (!state.refused) setTimeout(connect, 1000);
  };
}

function onGatewayMessage(message) {
  if (message.type === "welcome") {
    state.welcomed = true;
    $("connection").textContent = "connected";
  } else if (message.type === "status") {
    state.status = message;
  } else if (message.type === "error") {
    $("message").textContent = `${message.code}: ${message.message}`;
  }
  render();
}

function armState() {
  const s = state.status;
  if (!state.welcomed || !s) return "offline";
  if (s.estop_latched) return "estop";
  return s.deadman_held && !s.hold_reason ? "active" : "hold";
}

function render() {
  const s = state.status;
  const arm = armState();
  $("arm").textContent = arm;
  $("arm").dataset.state = arm;
  $("role").textContent = s ? s.role : "-";
  $("deadman").textContent = s && s.deadman_held ? "held" : "released";
  $("estop").textContent = s && s.estop_latched ? "LATCHED" : "clear";
  $("hold-reason").textContent = (s && s.hold_reason) || "-";
  $("frames-sent").textContent = String(state.seq);
}

function canStream() {
  const { ws, session, status } = state;
  return (
    ws !== null && ws.readyState === WebSocket.OPEN && state.welcomed && status !== null && status.role === "control" &&
    session !== null && session.visibilityState === "visible" && document.visibilityState === "visible"
  );
}

function pause(reason) {
  if (state.streaming && state.ws && state.ws.readyState === WebSocket.OPEN) {
    state.ws.send(JSON.stringify({ type: "pause", reason }));
  }
  state.streaming = false;
}

async function enterVR() {
  const session = await navigator.xr.requestSession("immersive-vr", {
    requiredFeatures: ["local-floor"],
    optionalFeatures: ["hand-tracking"],
  });
  const canvas = document.createElement("canvas");
  state.gl = canvas.getContext("webgl", { xrCompatible: true });
  if (state.gl) {
    await session.updateRenderState({ baseLayer: new XRWebGLLayer(session, state.gl) });
  }
  state.refSpace = await session.requestReferenceSpace("local-floor");
  state.session = session;
  session.addEventListener("end", () => {
    pause("session ended");
    state.session = null;
    $("xr").textContent = "ended";
  });
  session.addEventListener("visibilitychange", () => {
    $("xr").textContent = session.visibilityState;
    if (session.visibilityState !== "visible") pause(`session ${session.visibilityState}`);
  });
  $("xr").textContent = session.visibilityState;
  session.requestAnimationFrame(onXRFrame);
}

function onXRFrame(time, frame) {
  const session = frame.session;
  session.requestAnimationFrame(onXRFrame);
  drawClearColour(session);
  if (!canStream()) {
    pause("not streaming");
    return;
  }
  const viewer = frame.getViewerPose(state.refSpace);
  if (!viewer || state.ws.bufferedAmount > MAX_BUFFERED_BYTES) return;
  const message = {
    type: "frame",
    seq: state.seq,
    t_ms: performance.now(),
    visibility: session.visibilityState,
    head: poseOf(viewer.transform),
    left: null,
    right: null,
  };
  for (const source of session.inputSources) {
    if (source.handedness === "left" || source.handedness === "right") {
      message[source.handedness] = readInputSource(frame, source);
    }
  }
  state.ws.send(JSON.stringify(message));
  state.streaming = true;
  state.seq += 1;
  if (state.seq % 30 === 0) render();
}

function poseOf(transform) {
  const p = transform.position;
  const q = transform.orientation;
  return { p: [p.x, p.y, p.z], q: [q.x, q.y, q.z, q.w] };
}

function readInputSource(frame, source) {
  const grip = source.gripSpace ? frame.getPose(source.gripSpace, state.refSpace) : null;
  const gamepad = source.gamepad;
  return {
    grip: grip ? poseOf(grip.transform) : null,
    // Unmapped xr-standard slots may come as null (IWER does this); the gateway wants numbers.
    buttons: gamepad ? gamepad.buttons.map((b) => ({ pressed: !!(b && b.pressed), value: (b && b.value) || 0 })) : [],
    axes: gamepad ? Array.from(gamepad.axes, (a) => (Number.isFinite(a) ? a : 0)) : [],
    hand: source.hand ? readHandJoints(frame, source.hand) : null,
  };
}

function readHandJoints(frame, hand) {
  const joints = [];
  for (const jointSpace of hand.values()) { // XRHand iterates in WebXR Hand Input order (25 joints)
    const pose = frame.getJointPose(jointSpace, state.refSpace);
    if (!pose) return null;
    const { p, q } = poseOf(pose.transform);
    joints.push([...p, ...q]);
  }
  return joints;
}

function drawClearColour(session) {
  const layer = session.renderState.baseLayer;
  if (!state.gl || !layer) return;
  const gl = state.gl;
  const [r, g, b] = CLEAR_RGB[armState()];
  gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
  gl.clearColor(r, g, b, 1.0);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
}

document.addEventListener("visibilitychange", () => {
  if (document.visibilityState !== "visible") pause("page hidden");
});

async function init() {
  const button = $("enter-vr");
  button.addEventListener("click", () => enterVR().catch((err) => { $("xr").textContent = `failed: ${err.message}`; }));
  if (!token) $("connection").textContent = "no token in the URL: open the URL the gateway printed";
  else connect();
  const supported = navigator.xr ? await navigator.xr.isSessionSupported("immersive-vr") : false;
  button.disabled = !supported;
  if (!supported) $("xr").textContent = window.isSecureContext ? "immersive-vr not supported" : "needs https or localhost";
}

init();
