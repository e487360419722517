// robodyn replay viewer: draws the scene written by robodyn.viewer with three.js (the global THREE).
// z is up; lengths in metres. The page exposes window.robodyn (seek, play, pause, benchmark, ...) for tests.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("robodyn-data").textContent);
  const $ = (id) => document.getElementById(id);

  function decode(a) {
    if (!a) return null;
    const bin = atob(a.b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    if (a.dtype === "i32") return new Int32Array(bytes.buffer);
    if (a.dtype === "u32") return new Uint32Array(bytes.buffer);
    return new Float32Array(bytes.buffer);
  }

  function fail(text) {
    const m = $("message");
    m.textContent = text;
    m.style.display = "block";
    window.robodyn = { ready: false, error: text };
  }

  // ------------------------------------------------------------------ data
  const times = decode(D.times);
  const F = times.length;
  const NB = D.bodies.length;
  const POS = decode(D.pos), QUAT = decode(D.quat);
  const R = D.bounds.radius;
  const t0 = times[0], t1 = times[F - 1];

  let pending = false, playing = false, speed = D.speed || 1, last = null, renders = 0;
  const frameTimes = [];

  // ------------------------------------------------------------------ renderer, camera, lights
  // quality options in the address: ?antialias=0&shadows=0&resolution=0.5 (for slow software renderers)
  const opts = new URLSearchParams(window.location.search);
  const opt = (name, dflt) => (opts.has(name) ? parseFloat(opts.get(name)) : dflt);
  function rendererName() {
    // the GL renderer's name, from a throwaway context: software rasterisers (SwiftShader, llvmpipe)
    // get no antialiasing and no shadows by default, which cost them most of their frame time
    try {
      const gl = document.createElement("canvas").getContext("webgl2");
      const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
      return info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
    } catch (e) {
      return "";
    }
  }
  const glName = rendererName();
  const software = /swiftshader|llvmpipe|softpipe|software/i.test(glName);
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: opt("antialias", software ? 0 : 1) > 0 });
  } catch (e) {
    fail("This replay needs WebGL, which the browser did not provide: " + e.message);
    return;
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2) * opt("resolution", 1));
  renderer.shadowMap.enabled = opt("shadows", 1) > 0;
  renderer.shadowMap.type = THREE.PCFSoftShadowMap;
  $("view").appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xe9edf2);
  const camera = new THREE.PerspectiveCamera(40, 1, R / 200, R * 200);
  camera.up.set(0, 0, 1);
  const centre = new THREE.Vector3().fromArray(D.bounds.center);

  scene.add(new THREE.HemisphereLight(0xffffff, 0x6d6a64, 1.6).translateZ(1));
  const sun = new THREE.DirectionalLight(0xffffff, 1.9);
  sun.position.copy(centre).add(new THREE.Vector3(0.8 * R, -1.2 * R, 2.4 * R));
  sun.target.position.copy(centre);
  sun.castShadow = true;
  sun.shadow.mapSize.set(1024, 1024);
  const sc = sun.shadow.camera;
  sc.left = sc.bottom = -1.6 * R;
  sc.right = sc.top = 1.6 * R;
  sc.near = 0.1 * R;
  sc.far = 6 * R;
  sun.shadow.bias = -0.0005;
  scene.add(sun, sun.target);
  const fill = new THREE.DirectionalLight(0xffffff, 0.7);
  fill.position.copy(centre).add(new THREE.Vector3(-1.5 * R, 1.0 * R, 0.6 * R));
  scene.add(fill);

  // ------------------------------------------------------------------ layers (legend toggles)
  const layers = {};
  function layer(name) {
    if (!layers[name]) {
      layers[name] = { objects: [], on: true };
    }
    return layers[name];
  }
  function inLayer(name, obj) {
    layer(name).objects.push(obj);
    return obj;
  }
  function setLayer(name, on) {
    const L = layers[name];
    if (!L) return false;
    L.on = on;
    for (const o of L.objects) o.visible = on && !o.userData.hidden;
    requestRender();
    return true;
  }

  // ------------------------------------------------------------------ bodies and shapes
  const bodyGroups = [];
  for (let b = 0; b < NB; b++) {
    const g = new THREE.Group();
    g.name = D.bodies[b];
    scene.add(g);
    bodyGroups.push(g);
  }
  const world = new THREE.Group();
  scene.add(world);
  const groupOf = (b) => (b < 0 ? world : bodyGroups[b]);
  const meshes = (D.meshes || []).map((m) => {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(decode(m.vertices), 3));
    geo.setIndex(new THREE.BufferAttribute(decode(m.triangles), 1));
    geo.computeVertexNormals();
    return geo;
  });
  const zUp = (geo) => geo.rotateX(Math.PI / 2); // three's capsules and cylinders run along y

  function shapeGeometry(s) {
    const z = s.size;
    switch (s.kind) {
      case "box": return new THREE.BoxGeometry(z[0], z[1], z[2]);
      case "sphere": return new THREE.SphereGeometry(z[0], 32, 16);
      case "capsule": return zUp(new THREE.CapsuleGeometry(z[0], z[1], 8, 24));
      case "cylinder": return zUp(new THREE.CylinderGeometry(z[0], z[0], z[1], 32));
      case "mesh": return meshes[s.mesh];
      case "plane": return new THREE.PlaneGeometry(s.plane.size, s.plane.size).translate(s.plane.offset[0], s.plane.offset[1], 0);
    }
    return null;
  }

  // physically based shading on a GPU; Lambert (diffuse only, far cheaper per pixel) on a software renderer
  const lambert = opt("lambert", software ? 1 : 0) > 0;
  const material = (rgb, opacity, extra) => {
    const o = Object.assign({ color: new THREE.Color(rgb[0], rgb[1], rgb[2]), roughness: 0.6, metalness: 0.05,
      transparent: opacity < 1, opacity: opacity, depthWrite: opacity >= 1 }, extra || {});
    if (!lambert) return new THREE.MeshStandardMaterial(o);
    delete o.roughness;
    delete o.metalness;
    return new THREE.MeshLambertMaterial(o);
  };

  for (const s of D.shapes) {
    const geo = shapeGeometry(s);
    if (!geo) continue;
    const extra = s.kind === "plane" ? { roughness: 0.95 } : s.kind === "mesh" ? { side: THREE.DoubleSide } : {};
    const mesh = new THREE.Mesh(geo, material(s.colour, s.opacity, extra));
    mesh.position.fromArray(s.pos);
    mesh.quaternion.fromArray(s.quat);
    mesh.castShadow = s.kind !== "plane";
    mesh.receiveShadow = true;
    mesh.name = s.name;
    groupOf(s.body).add(mesh);
    if (s.kind === "plane") {
      const n = Math.round(s.plane.size / s.plane.step);
      const grid = new THREE.GridHelper(n * s.plane.step, n, 0x7d8590, 0xa9afb8);
      grid.rotateX(Math.PI / 2);
      grid.position.set(s.plane.offset[0], s.plane.offset[1], 1e-4 * R);
      mesh.add(grid);
    }
    inLayer(s.layer, mesh);
  }
  if (D.bounds.floor !== null && D.bounds.floor !== undefined) {
    // a floor grid for robots without a ground geometry, with a shadow catcher under it
    const size = D.bounds.floorSize, step = D.bounds.grid, n = Math.round(size / step);
    const grid = new THREE.GridHelper(n * step, n, 0x8a919b, 0xb9bec6);
    grid.rotateX(Math.PI / 2);
    grid.position.set(centre.x, centre.y, D.bounds.floor);
    const catcher = new THREE.Mesh(new THREE.PlaneGeometry(size, size), new THREE.ShadowMaterial({ opacity: 0.22 }));
    catcher.position.set(centre.x, centre.y, D.bounds.floor - 1e-4 * R);
    catcher.receiveShadow = true;
    scene.add(inLayer("ground", grid), inLayer("ground", catcher));
    catcher.userData.shadowOnly = true;
  }

  // ------------------------------------------------------------------ skeleton (capsules between joint frames)
  const SK = D.skeleton;
  const skPoints = SK.points.map((p) => ({ body: p[0], offset: new THREE.Vector3(p[1], p[2], p[3]), world: new THREE.Vector3() }));
  const skLinks = [], skJoints = [];
  if (SK.segments.length || SK.joints.length || SK.bases.length) {
    const r = SK.radius;
    const linkMat = material(D.skeletonColour, 1, { roughness: 0.45, metalness: 0.15 });
    const jointMat = material([0.22, 0.25, 0.3], 1, { roughness: 0.5 });
    const unitCyl = new THREE.CylinderGeometry(r, r, 1, 20, 1, true);
    const cap = new THREE.SphereGeometry(r, 20, 10);
    const joint = new THREE.SphereGeometry(1.35 * r, 20, 12);
    for (const [a, b] of SK.segments) {
      const m = new THREE.Mesh(unitCyl, linkMat);
      const ca = new THREE.Mesh(cap, linkMat), cb = new THREE.Mesh(cap, linkMat);
      for (const o of [m, ca, cb]) { o.castShadow = true; scene.add(inLayer("skeleton", o)); }
      skLinks.push({ a, b, m, ca, cb });
    }
    for (const j of SK.joints) {
      const m = new THREE.Mesh(joint, jointMat);
      m.castShadow = true;
      scene.add(inLayer("skeleton", m));
      skJoints.push({ j, m });
    }
    for (const j of SK.bases) {
      const base = new THREE.Mesh(zUp(new THREE.CylinderGeometry(3 * r, 3.4 * r, 1.6 * r, 32)), jointMat);
      base.position.copy(skPoints[j].offset).add(new THREE.Vector3(0, 0, 0.8 * r));
      base.castShadow = true;
      base.receiveShadow = true;
      scene.add(inLayer("skeleton", base));
    }
  }

  // ------------------------------------------------------------------ frames overlay (triads and labels)
  const axisLen = 0.09 * R;
  function triad(len) {
    const g = new THREE.Group();
    const rad = Math.max(0.035 * len, 0.0015);
    const colours = [0xd62728, 0x2ca02c, 0x1f5fd6];
    for (let k = 0; k < 3; k++) {
      const m = new THREE.Mesh(new THREE.CylinderGeometry(rad, rad, len, 10).translate(0, len / 2, 0),
        new THREE.MeshBasicMaterial({ color: colours[k], depthTest: false }));
      if (k === 0) m.rotateZ(-Math.PI / 2);
      if (k === 2) m.rotateX(Math.PI / 2);
      m.renderOrder = 10;
      g.add(m);
    }
    return g;
  }
  const labelsEl = $("labels");
  const labels = [];
  function addLabel(text, obj) {
    const div = document.createElement("div");
    div.textContent = text;
    labelsEl.appendChild(div);
    labels.push({ div, obj });
  }
  for (let b = 0; b < NB; b++) {
    const t = triad(axisLen);
    bodyGroups[b].add(inLayer("frames", t));
    addLabel(D.bodies[b], t);
  }
  const worldTriad = triad(1.5 * axisLen);
  scene.add(inLayer("frames", worldTriad));
  addLabel("world", worldTriad);

  // ------------------------------------------------------------------ end-effector path and reference
  function polyline(arr, colour, radius, opacity) {
    // a thin tube through each run of finite points (WebGL lines are one pixel wide)
    const g = new THREE.Group();
    const mat = new THREE.MeshBasicMaterial({ color: colour, transparent: opacity < 1, opacity: opacity, depthWrite: opacity >= 1 });
    let run = [];
    const flush = () => {
      const pts = run.filter((p, i) => i === 0 || p.distanceTo(run[i - 1]) > 1e-4 * R);
      if (pts.length >= 2) {
        const curve = new THREE.CatmullRomCurve3(pts, false, "centripetal");
        g.add(new THREE.Mesh(new THREE.TubeGeometry(curve, Math.min(pts.length, 1500), radius, 5, false), mat));
      }
      run = [];
    };
    for (let k = 0; k < arr.length / 3; k++) {
      const x = arr[3 * k], y = arr[3 * k + 1], z = arr[3 * k + 2];
      if (Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(z)) run.push(new THREE.Vector3(x, y, z));
      else flush();
    }
    flush();
    return g;
  }
  let eePath = null, eeMarker = null;
  if (D.ee) {
    eePath = decode(D.ee.path);
    scene.add(inLayer("path", polyline(eePath, 0x1f5fd6, 0.0035 * R, 1)));
    if (D.ee.reference) scene.add(inLayer("path", polyline(decode(D.ee.reference), 0xf08c00, 0.0065 * R, 0.4)));
    eeMarker = new THREE.Mesh(new THREE.SphereGeometry(0.012 * R, 16, 8), new THREE.MeshBasicMaterial({ color: 0x1f5fd6, depthTest: false }));
    eeMarker.renderOrder = 11;
    scene.add(inLayer("path", eeMarker));
  }

  // ------------------------------------------------------------------ contacts: points, force arrows, friction cones
  const C = D.contacts;
  const contactPool = [];
  let COFF = null, CDATA = null;
  if (C) {
    COFF = decode(C.offsets);
    CDATA = decode(C.data);
    const pointGeo = new THREE.SphereGeometry(C.radius, 12, 8);
    const shaftGeo = new THREE.CylinderGeometry(1, 1, 1, 10).translate(0, 0.5, 0);
    const headGeo = new THREE.ConeGeometry(1, 1, 14).translate(0, 0.5, 0);
    const coneGeo = new THREE.ConeGeometry(1, 1, 28, 1, true).rotateX(Math.PI).translate(0, 0.5, 0); // apex at 0, open along +y
    const pointMat = new THREE.MeshBasicMaterial({ color: 0x111111, depthTest: false });
    const arrowMat = new THREE.MeshBasicMaterial({ color: 0xc41d1d, depthTest: false });
    const coneMat = new THREE.MeshBasicMaterial({ color: 0xf2b705, transparent: true, opacity: 0.28, side: THREE.DoubleSide, depthWrite: false });
    let most = 0;
    for (let k = 0; k < F; k++) most = Math.max(most, COFF[k + 1] - COFF[k]);
    for (let i = 0; i < most; i++) {
      const point = new THREE.Mesh(pointGeo, pointMat);
      const shaft = new THREE.Mesh(shaftGeo, arrowMat), head = new THREE.Mesh(headGeo, arrowMat);
      const cone = new THREE.Mesh(coneGeo, coneMat);
      point.renderOrder = 12; shaft.renderOrder = head.renderOrder = 12; cone.renderOrder = 5;
      scene.add(inLayer("contacts", point), inLayer("contacts", shaft), inLayer("contacts", head), inLayer("cones", cone));
      contactPool.push({ point, shaft, head, cone });
    }
  }
  const Y = new THREE.Vector3(0, 1, 0), tmpV = new THREE.Vector3(), tmpN = new THREE.Vector3();
  function place(obj, at, dir, radius, length) {
    obj.position.copy(at);
    obj.quaternion.setFromUnitVectors(Y, dir);
    obj.scale.set(radius, length, radius);
  }
  function showContacts(k) {
    if (!C) return;
    const lo = COFF[k], n = COFF[k + 1] - lo;
    const shaftR = 0.006 * R, headR = 0.016 * R;
    for (let i = 0; i < contactPool.length; i++) {
      const P = contactPool[i];
      const hide = i >= n;
      for (const o of [P.point, P.shaft, P.head, P.cone]) o.userData.hidden = hide;
      if (!hide) {
        const d = (lo + i) * 10;
        const at = new THREE.Vector3(CDATA[d], CDATA[d + 1], CDATA[d + 2]);
        P.point.position.copy(at);
        tmpV.set(CDATA[d + 3], CDATA[d + 4], CDATA[d + 5]);
        tmpN.set(CDATA[d + 6], CDATA[d + 7], CDATA[d + 8]);
        const mag = tmpV.length(), len = Math.min(mag * C.scale, C.clip);
        const loaded = tmpV.dot(tmpN) > 0;
        P.shaft.userData.hidden = P.head.userData.hidden = !(len > 1e-6);
        if (len > 1e-6) {
          const dir = tmpV.clone().divideScalar(mag);
          const head = Math.min(0.35 * len, 0.05 * R);
          place(P.shaft, at, dir, shaftR, len - head);
          place(P.head, at.clone().addScaledVector(dir, len - head), dir, headR, head);
        }
        P.cone.userData.hidden = !loaded;
        if (loaded) {
          const mu = CDATA[d + 9], h = C.cone;
          place(P.cone, at, tmpN.clone().normalize(), mu * h, h);
        }
      }
      const onC = layers.contacts.on, onK = layers.cones ? layers.cones.on : false;
      P.point.visible = onC && !P.point.userData.hidden;
      P.shaft.visible = onC && !P.shaft.userData.hidden;
      P.head.visible = onC && !P.head.userData.hidden;
      P.cone.visible = onK && !P.cone.userData.hidden;
    }
  }

  // ------------------------------------------------------------------ marker sets and error lines (calibration)
  const highlights = [];
  for (const m of D.markers || []) {
    const pts = decode(m.points), n = pts.length / 3;
    const inst = new THREE.InstancedMesh(new THREE.SphereGeometry(m.radius, 14, 8), material(m.colour, 1), n);
    const M = new THREE.Matrix4();
    for (let i = 0; i < n; i++) inst.setMatrixAt(i, M.makeTranslation(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]));
    inst.castShadow = true;
    scene.add(inLayer(m.name, inst));
    if (m.highlight) {
      const h = new THREE.Mesh(new THREE.SphereGeometry(3 * m.radius, 20, 10),
        new THREE.MeshBasicMaterial({ color: 0xffa000, transparent: true, opacity: 0.55, depthTest: false }));
      h.renderOrder = 9;
      scene.add(inLayer(m.name, h));
      highlights.push({ pts, h });
    }
  }
  for (const l of D.lines || []) {
    const a = decode(l.a), b = decode(l.b);
    const pos = new Float32Array(2 * a.length);
    for (let i = 0; i < a.length / 3; i++) {
      pos.set(a.subarray(3 * i, 3 * i + 3), 6 * i);
      pos.set(b.subarray(3 * i, 3 * i + 3), 6 * i + 3);
    }
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    scene.add(inLayer(l.name, new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color: new THREE.Color(l.colour[0], l.colour[1], l.colour[2]) }))));
  }

  // ------------------------------------------------------------------ state at a time
  let now = t0;
  const qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
  function frameAt(t) {
    // k with times[k] <= t < times[k + 1], and the fraction of the way to k + 1
    if (t <= t0) return [0, 0];
    if (t >= t1) return [F - 1, 0];
    let lo = 0, hi = F - 1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (times[mid] <= t) lo = mid; else hi = mid;
    }
    return [lo, (t - times[lo]) / (times[hi] - times[lo])];
  }
  function apply(t) {
    now = Math.min(Math.max(t, t0), t1);
    const [k, f] = frameAt(now);
    const k2 = Math.min(k + 1, F - 1);
    for (let b = 0; b < NB; b++) {
      const g = bodyGroups[b], i = (k * NB + b), j = (k2 * NB + b);
      g.position.set(POS[3 * i] + f * (POS[3 * j] - POS[3 * i]), POS[3 * i + 1] + f * (POS[3 * j + 1] - POS[3 * i + 1]),
        POS[3 * i + 2] + f * (POS[3 * j + 2] - POS[3 * i + 2]));
      qa.fromArray(QUAT, 4 * i);
      qb.fromArray(QUAT, 4 * j);
      g.quaternion.slerpQuaternions(qa, qb, f);
      g.updateMatrixWorld(true);
    }
    for (const p of skPoints) {
      p.world.copy(p.offset);
      if (p.body >= 0) p.world.applyMatrix4(bodyGroups[p.body].matrixWorld);
    }
    for (const L of skLinks) {
      const a = skPoints[L.a].world, b = skPoints[L.b].world;
      const len = a.distanceTo(b);
      L.m.position.copy(a).add(b).multiplyScalar(0.5);
      if (len > 1e-9) L.m.quaternion.setFromUnitVectors(Y, tmpV.copy(b).sub(a).divideScalar(len));
      L.m.scale.set(1, Math.max(len, 1e-9), 1);
      L.ca.position.copy(a);
      L.cb.position.copy(b);
    }
    for (const J of skJoints) J.m.position.copy(skPoints[J.j].world);
    const kn = f < 0.5 ? k : k2; // contacts and markers: the nearest frame
    showContacts(kn);
    if (eeMarker) {
      const p = eePath;
      eeMarker.position.set(p[3 * k] + f * (p[3 * k2] - p[3 * k]), p[3 * k + 1] + f * (p[3 * k2 + 1] - p[3 * k + 1]),
        p[3 * k + 2] + f * (p[3 * k2 + 2] - p[3 * k + 2]));
      eeMarker.userData.hidden = !Number.isFinite(eeMarker.position.x);
      eeMarker.visible = layers.path.on && !eeMarker.userData.hidden;
    }
    for (const H of highlights) H.h.position.fromArray(H.pts, 3 * Math.min(kn, H.pts.length / 3 - 1));
    $("slider").value = String(now);
    const label = D.timeLabel === "pose" ? `pose ${kn + 1} / ${F}` : `t = ${now.toFixed(3)} / ${t1.toFixed(3)} s`;
    $("time").textContent = label;
    requestRender();
  }

  // ------------------------------------------------------------------ camera control (orbit, pan, zoom)
  const view = { target: new THREE.Vector3(), az: 0, el: 0, dist: 1 };
  function frameScene() {
    // look at the centre of the scene's box from the default direction, from just far enough that
    // all 8 corners are in view (with a margin for the panels)
    view.target.copy(centre);
    view.az = D.view.azimuth;
    view.el = D.view.elevation;
    const ty = Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2) * 0.8, tx = ty * camera.aspect * 0.96;
    const ce = Math.cos(view.el);
    const back = new THREE.Vector3(ce * Math.cos(view.az), ce * Math.sin(view.az), Math.sin(view.el));
    const right = new THREE.Vector3(-Math.sin(view.az), Math.cos(view.az), 0);
    const up = new THREE.Vector3().crossVectors(back, right);
    const lo = D.bounds.lo, hi = D.bounds.hi;
    let d = 0;
    for (let c = 0; c < 8; c++) {
      const p = new THREE.Vector3(c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]).sub(centre);
      const z = p.dot(back);
      d = Math.max(d, z + Math.abs(p.dot(right)) / tx, z + Math.abs(p.dot(up)) / ty);
    }
    view.dist = Math.max(d, 0.2 * R);
    // move the scene a little down the screen, away from the panels at the top
    view.target.addScaledVector(up, 0.05 * view.dist * Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2));
    updateCamera();
  }
  function updateCamera() {
    const ce = Math.cos(view.el);
    camera.position.set(view.target.x + view.dist * ce * Math.cos(view.az), view.target.y + view.dist * ce * Math.sin(view.az),
      view.target.z + view.dist * Math.sin(view.el));
    camera.lookAt(view.target);
    camera.updateMatrixWorld();
    requestRender();
  }
  const canvas = renderer.domElement;
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const s = view.dist * 2 * Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2) / canvas.clientHeight;
      const right = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 0);
      const up = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 1);
      view.target.addScaledVector(right, -dx * s).addScaledVector(up, dy * s);
    } else {
      view.az -= dx * 0.006;
      view.el = Math.min(Math.max(view.el + dy * 0.006, -1.5), 1.5);
    }
    updateCamera();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    view.dist *= Math.exp(0.0012 * e.deltaY);
    updateCamera();
  }, { passive: false });
  canvas.addEventListener("dblclick", frameScene);

  // ------------------------------------------------------------------ legend
  const legend = $("legend");
  function legendItem(name, text, colour, on) {
    if (!layers[name]) return;
    const label = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = on;
    box.dataset.layer = name;
    box.addEventListener("change", () => setLayer(name, box.checked));
    const sw = document.createElement("span");
    sw.className = "sw";
    sw.style.background = colour;
    label.append(box, sw, document.createTextNode(" " + text));
    legend.appendChild(label);
    setLayer(name, on);
  }
  const css = (rgb) => `rgb(${Math.round(255 * rgb[0])},${Math.round(255 * rgb[1])},${Math.round(255 * rgb[2])})`;
  legendItem("bodies", "bodies (visual and collision shapes)", "#c7ccd6", true);
  legendItem("collision", "collision shapes under visuals", "#7f9cc0", false);
  legendItem("skeleton", "links (capsules between joints)", css(D.skeletonColour), true);
  legendItem("ground", "ground and grid", "#d9d9d3", true);
  legendItem("frames", "body frames (x y z)", "linear-gradient(90deg,#d62728 33%,#2ca02c 33% 66%,#1f5fd6 66%)", false);
  legendItem("contacts", "contact points, forces", "#c41d1d", true);
  legendItem("cones", "friction cones (loaded contacts)", "#f2b705", true);
  legendItem("path", D.ee ? `${D.ee.name} path` + (D.ee.reference ? " (blue), reference (orange)" : "") : "path",
    D.ee && D.ee.reference ? "linear-gradient(90deg,#1f5fd6 50%,#f0a030 50%)" : "#1f5fd6", true);
  for (const m of D.markers || []) legendItem(m.name, m.name, css(m.colour), true);
  for (const l of D.lines || []) legendItem(l.name, l.name, css(l.colour), true);
  if (D.notes && D.notes.length) {
    const note = document.createElement("div");
    note.className = "note";
    note.textContent = D.notes.join("\n");
    legend.appendChild(note);
  }
  $("title").textContent = D.title;
  $("subtitle").textContent = D.subtitle;

  // ------------------------------------------------------------------ rendering and playback
  const proj = new THREE.Vector3();
  function updateLabels() {
    const on = layers.frames && layers.frames.on;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    for (const L of labels) {
      if (!on) { L.div.style.display = "none"; continue; }
      L.obj.getWorldPosition(proj).project(camera);
      const visible = proj.z < 1 && Math.abs(proj.x) < 1 && Math.abs(proj.y) < 1;
      L.div.style.display = visible ? "block" : "none";
      L.div.style.left = `${(0.5 + 0.5 * proj.x) * w}px`;
      L.div.style.top = `${(0.5 - 0.5 * proj.y) * h}px`;
    }
  }
  function render() {
    renderer.render(scene, camera);
    updateLabels();
    renders++;
  }
  // adaptive quality: when playback runs below ~15 fps (software rendering), drop shadows, then resolution
  const QUALITY = [{ shadows: renderer.shadowMap.enabled, res: 1 }, { shadows: false, res: 1 },
    { shadows: false, res: 0.7 }, { shadows: false, res: 0.5 }];
  const basePixelRatio = renderer.getPixelRatio();
  let quality = 0, sinceChange = [];
  function setQuality(level) {
    quality = Math.max(0, Math.min(level, QUALITY.length - 1));
    const Q = QUALITY[quality];
    if (renderer.shadowMap.enabled !== Q.shadows) {
      renderer.shadowMap.enabled = Q.shadows;
      scene.traverse((o) => {
        if (o.material) o.material.needsUpdate = true;
        if (o.userData.shadowOnly) o.userData.hidden = !Q.shadows; // a shadow catcher without shadows: skip it
      });
      if (layers.ground) setLayer("ground", layers.ground.on);
    }
    renderer.setPixelRatio(basePixelRatio * Q.res);
    resize();
    $("quality").textContent = quality ? "reduced quality (" + (software ? "software renderer" : "slow renderer") + ")" : "";
    sinceChange = [];
    return quality;
  }
  function adapt(interval) {
    sinceChange.push(interval);
    if (sinceChange.length < 24 || opts.get("adaptive") === "0") return;
    const sorted = sinceChange.slice().sort((a, b) => a - b);
    if (sorted[sorted.length >> 1] > 66 && quality < QUALITY.length - 1) setQuality(quality + 1);
    else sinceChange = [];
  }
  function loop(stamp) {
    pending = false;
    if (playing) {
      if (last !== null) {
        frameTimes.push(stamp - last);
        if (frameTimes.length > 600) frameTimes.shift();
        adapt(stamp - last);
        let t = now + speed * (stamp - last) / 1000 * (D.timeLabel === "pose" ? D.posesPerSecond : 1);
        if (t > t1) t = t0 + (t - t1) % Math.max(t1 - t0, 1e-9);
        apply(t);
      }
      last = stamp;
      requestRender();
    }
    render();
  }
  function requestRender() {
    if (!pending) {
      pending = true;
      requestAnimationFrame(loop);
    }
  }
  function setPlaying(on) {
    playing = on && F > 1;
    last = null;
    $("play").innerHTML = playing ? "&#10074;&#10074; Pause" : "&#9654; Play";
    requestRender();
  }
  function resize() {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h, false);
    canvas.style.width = w + "px";
    canvas.style.height = h + "px";
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    requestRender();
  }

  const slider = $("slider");
  slider.min = String(t0);
  slider.max = String(t1);
  slider.addEventListener("input", () => apply(parseFloat(slider.value)));
  $("play").addEventListener("click", (e) => { setPlaying(!playing); e.currentTarget.blur(); }); // keys go to the page
  $("speed").addEventListener("change", (e) => { speed = parseFloat(e.target.value); });
  $("reset").addEventListener("click", frameScene);
  window.addEventListener("resize", resize);
  window.addEventListener("keydown", (e) => {
    if (["SELECT", "INPUT", "BUTTON"].includes(e.target.tagName)) return; // the control handles its own keys
    const [k] = frameAt(now);
    if (e.key === " ") { setPlaying(!playing); e.preventDefault(); }
    else if (e.key === "ArrowRight") apply(times[Math.min(k + 1, F - 1)]);
    else if (e.key === "ArrowLeft") apply(times[Math.max(now > times[k] ? k : k - 1, 0)]);
    else if (e.key === "Home") apply(t0);
    else if (e.key === "End") apply(t1);
  });
  const option = [...$("speed").options].find((o) => parseFloat(o.value) === speed);
  if (option) option.selected = true;

  resize();
  frameScene();
  if (software && !opts.has("shadows")) setQuality(1); // a software renderer: no shadows from the start
  apply(t0);
  render();
  if (D.autoplay) setPlaying(true);

  // ------------------------------------------------------------------ the page's API (tests, scripting)
  window.robodyn = {
    ready: true,
    renderer: renderer, scene: scene,
    frames: F, start: t0, end: t1,
    time: () => now,
    seek: (t) => { apply(t); render(); return now; },
    play: () => setPlaying(true),
    pause: () => setPlaying(false),
    playing: () => playing,
    setLayer: setLayer,
    quality: () => quality,
    glRenderer: glName,
    software: software,
    setQuality: setQuality,
    layers: () => Object.fromEntries(Object.entries(layers).map(([k, v]) => [k, v.on])),
    renders: () => renders,
    contactsShown: () => contactPool.filter((P) => P.point.visible).length,
    // frame time (ms) of n frames across the run: update the scene, render, and wait for the GPU (1-pixel read)
    benchmark: (n) => {
      const gl = renderer.getContext(), px = new Uint8Array(4), ms = [];
      for (let i = 0; i < n; i++) {
        const a = performance.now();
        apply(t0 + (t1 - t0) * i / Math.max(n - 1, 1));
        render();
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        ms.push(performance.now() - a);
      }
      ms.sort((x, y) => x - y);
      return { frames: n, mean_ms: ms.reduce((s, x) => s + x, 0) / n, median_ms: ms[n >> 1], p95_ms: ms[Math.floor(0.95 * (n - 1))], max_ms: ms[n - 1] };
    },
    playbackIntervals: () => frameTimes.slice(),
    // the screen box (CSS px) of the bodies' shapes at the current time: where the robot is
    screenBox: () => {
      const box = new THREE.Box3();
      for (const g of bodyGroups) box.expandByObject(g);
      for (const L of skLinks) box.expandByObject(L.m).expandByObject(L.ca).expandByObject(L.cb);
      let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
      const w = canvas.clientWidth, h = canvas.clientHeight;
      for (let c = 0; c < 8; c++) {
        proj.set(c & 1 ? box.max.x : box.min.x, c & 2 ? box.max.y : box.min.y, c & 4 ? box.max.z : box.min.z).project(camera);
        const x = (0.5 + 0.5 * proj.x) * w, y = (0.5 - 0.5 * proj.y) * h;
        x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
      }
      return { x0, y0, x1, y1 };
    },
  };
})();
