// The `stylegestures view` page: plays a BVH (and its speech) with three.js.
// Bundled by build.sh into three-bvh.min.js, which the CLI embeds in one HTML file.
import {
  AnimationMixer, BufferAttribute, BufferGeometry, Color, GridHelper, PerspectiveCamera, Points,
  PointsMaterial, Scene, SkeletonHelper, Vector3, WebGLRenderer,
} from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';

// Page errors go into the report too, so a headless check can see them.
const errors = [];
function recordError(message) { errors.push(String(message)); }
window.addEventListener('error', (e) => recordError(e.message));
window.addEventListener('unhandledrejection', (e) => recordError(e.reason));
for (const level of ['error', 'warn']) {
  const original = console[level].bind(console);
  console[level] = (...args) => { recordError(args.join(' ')); original(...args); };
}

// Where the bones are in the world at the current pose (Box3.setFromObject is empty on bones).
function boneBounds(bones) {
  const min = new Vector3(Infinity, Infinity, Infinity);
  const max = new Vector3(-Infinity, -Infinity, -Infinity);
  const p = new Vector3();
  for (const bone of bones) {
    bone.getWorldPosition(p);
    min.min(p);
    max.max(p);
  }
  return { min, max };
}

// Looks at the skeleton from the front (+Z), far enough that its height fills ~70% of the view.
function frameCamera(camera, bones) {
  const { min, max } = boneBounds(bones);
  const centre = min.clone().add(max).multiplyScalar(0.5);
  const size = max.clone().sub(min);
  const extent = Math.max(size.y, size.x * 0.75, 1e-3);
  const distance = (extent / 0.7) / (2 * Math.tan((camera.fov * Math.PI) / 360));
  camera.position.set(centre.x, centre.y, centre.z + distance + size.z);
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.lookAt(centre);
  camera.updateProjectionMatrix();
  return { centre, extent, floor: min.y };
}

function formatTime(t) { return t.toFixed(2) + ' s'; }

export function start({ bvhText, hasAudio }) {
  const stage = document.getElementById('stage');
  const playButton = document.getElementById('play');
  const seek = document.getElementById('seek');
  const timeLabel = document.getElementById('time');
  const audio = document.getElementById('audio');
  const report = document.getElementById('report');

  const { skeleton, clip } = new BVHLoader().parse(bvhText);
  const root = skeleton.bones[0];
  const scene = new Scene();
  scene.background = new Color(0xf4f4f4);
  scene.add(root);
  const helper = new SkeletonHelper(root);
  scene.add(helper);
  // WebGL draws the helper's lines 1 px wide whatever linewidth says: dots on the joints
  // (a fixed size on screen) make the figure easy to read.
  const jointPositions = new Float32Array(skeleton.bones.length * 3);
  const jointGeometry = new BufferGeometry();
  jointGeometry.setAttribute('position', new BufferAttribute(jointPositions, 3));
  const joints = new Points(
    jointGeometry,
    new PointsMaterial({ color: 0xd0552a, size: 6, sizeAttenuation: false }),
  );
  joints.frustumCulled = false;
  scene.add(joints);
  const p = new Vector3();
  function placeJoints() {
    skeleton.bones.forEach((bone, i) => {
      bone.getWorldPosition(p);
      jointPositions.set([p.x, p.y, p.z], 3 * i);
    });
    jointGeometry.attributes.position.needsUpdate = true;
  }

  const mixer = new AnimationMixer(root);
  mixer.clipAction(clip).play();
  mixer.setTime(0);
  root.updateMatrixWorld(true);

  const renderer = new WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  stage.appendChild(renderer.domElement);
  const camera = new PerspectiveCamera(35, 1, 0.01, 1000);
  const framing = frameCamera(camera, skeleton.bones);
  const grid = new GridHelper(framing.extent * 3, 12, 0xbbbbbb, 0xdddddd);
  grid.position.set(framing.centre.x, framing.floor, framing.centre.z);
  scene.add(grid);

  function resize() {
    const width = stage.clientWidth || window.innerWidth;
    const height = stage.clientHeight || window.innerHeight;
    renderer.setSize(width, height);
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
  }
  window.addEventListener('resize', resize);
  resize();

  // One clock for picture and sound: the audio element when there is speech, else our own.
  const duration = clip.duration;
  seek.max = String(duration);
  let playing = false;
  let ownTime = 0;
  let lastTick = performance.now();
  const now = () => (hasAudio ? audio.currentTime : ownTime);
  function setTime(t) {
    const clamped = Math.min(Math.max(t, 0), duration);
    if (hasAudio) audio.currentTime = clamped; else ownTime = clamped;
  }
  function setPlaying(on) {
    playing = on;
    playButton.textContent = on ? 'Pause' : 'Play';
    if (hasAudio) { if (on) audio.play().catch(recordError); else audio.pause(); }
    lastTick = performance.now();
  }
  playButton.addEventListener('click', () => {
    if (!playing && now() >= duration) setTime(0);
    setPlaying(!playing);
  });
  seek.addEventListener('input', () => setTime(Number(seek.value)));
  if (hasAudio) audio.addEventListener('ended', () => setPlaying(false));

  function tick() {
    const t = performance.now();
    if (playing && !hasAudio) {
      ownTime += (t - lastTick) / 1000;
      if (ownTime >= duration) { ownTime = duration; setPlaying(false); }
    }
    lastTick = t;
    const time = Math.min(now(), duration);
    mixer.setTime(time);
    placeJoints();
    seek.value = String(time);
    timeLabel.textContent = formatTime(time) + ' / ' + formatTime(duration);
    renderer.render(scene, camera);
    requestAnimationFrame(tick);
  }
  placeJoints();
  renderer.render(scene, camera);
  requestAnimationFrame(tick);

  const gl = renderer.getContext();
  report.textContent = JSON.stringify({
    bones: skeleton.bones.length,
    duration,
    tracks: clip.tracks.length,
    webgl: gl !== null && !gl.isContextLost(),
    errors,
  });
  document.body.dataset.ready = '1';
}
