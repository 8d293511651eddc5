// Private to the marching-cubes translation units: the edge-based extractor over any grid source
// (the samples path, marching_cubes_edges.cpp, and the spline path at refine 1,
// marching_cubes_field.cpp). Marching cubes by edge-based passes over grid rows, after Flying Edges (Schroeder, Maynard & Geveci, "Flying Edges: A High-Performance Scalable
// Isocontouring Algorithm", LDAV 2015): every pass is independent per row, so rows run in
// parallel, and the output is written once, into arrays sized in advance, with no edge hash or
// stitching. Same case table, face decisions, vertex positions and normals as the slab sweep
// (marching_cubes.cpp), so on the samples the two give the same mesh up to vertex numbering.
//
//   pass 1  classify: one bit per grid point (inside = value > iso), 64 points of a row per word.
//           On the samples, the only pass over the volume; the bits are 1/32 of its size.
//   pass 2  count, per grid row (y, z): the crossed x edges of the row, the crossed y and z edges
//           leaving it (each a popcount of an XOR of two rows' bits), and for the row of cells
//           (y, z) the triangles and loop-centre vertices of its cells. Cells with no sign change
//           are dropped 64 at a time by bit operations (this is Flying Edges' trimming: a word of
//           rows with nothing crossed costs one test).
//   prefix  sums of the counts over rows give each row its first vertex and first triangle.
//   pass 3  generate: a row writes its edge vertices (x edges, then y, then z, each in x order,
//           then its cells' centre vertices) and its cells' triangles at its offsets. The id of
//           the vertex on an edge is its row's offset plus the number of crossed edges of that
//           family before it in that row: a popcount, no lookup table.
//
// The ids depend only on the volume, so the mesh does not depend on the thread count.
#pragma once

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "isospline/core/bit_count.h"
#include "isospline/core/check.h"
#include "isospline/core/error.h"
#include "isospline/core/uninitialized_array.h"
#include "marching_cubes_engine.h"

namespace isospline::mc {

using Word = uint64_t;
constexpr int kWordBits = 64;

inline int popcount(Word w) { return bitCount(w); }
// The bits below bit `b` (0 <= b < 64).
inline Word below(int b) { return (Word(1) << b) - 1; }

// A row of float values classified into words: bit x % 64 of word x / 64 is set when value x is
// > isoFloat (floatThreshold). Bits past nx stay 0.
inline void classifyRow(const float* values, int64_t nx, float isoFloat, Word* out) {
  const int64_t words = (nx + kWordBits - 1) / kWordBits;
  for (int64_t w = 0; w < words; ++w) {
    const int64_t x0 = w * kWordBits;
    const float* v = values + x0;
    const int64_t count = std::min<int64_t>(kWordBits, nx - x0);
    Word bits = 0;
    int64_t i = 0;
#if defined(__SSE2__)
    // 4 comparisons per instruction (also in a row's last, partial word: on the abdomen CT's 122
    // samples a row, that word was half the row); NaN compares false, as `v > iso` does below.
    const __m128 threshold = _mm_set1_ps(isoFloat);
    for (; i + 4 <= count; i += 4)
      bits |= Word(unsigned(_mm_movemask_ps(_mm_cmpgt_ps(_mm_loadu_ps(v + i), threshold)))) << i;
#endif
    for (; i < count; ++i) bits |= Word(v[i] > isoFloat) << i;
    out[w] = bits;
  }
}

// Per grid row: crossed edges of each family owned by the row (x edges in the row, y and z edges
// from it to the next row up in y and in z), and the loop-centre vertices and triangles of the
// row of cells with the same (y, z).
struct RowCounts {
  uint32_t xEdges, yEdges, zEdges, centres, triangles;  // no initialisers: UninitializedArray
  uint32_t firstDecision;  // the row's first face decisions in its plane's (see decisions_)
  uint32_t vertices() const { return xEdges + yEdges + zEdges + centres; }
};

// The grid and its values come from `Source`:
//   Dims dims()                                 grid points per axis (each >= 2)
//   void classifyPlanes(z0, z1, Word* out)      the inside bits of planes z0 .. z1 - 1, row y of
//                                               plane z at out + (y + ny (z - z0)) * words (words =
//                                               ceil(nx / 64)); bits past nx 0; called from
//                                               several threads at once
//   double value(x, y, z)                       the value at a grid point
//   void cornerValues(x, y, z, corners, v[8])   a cell's corner values (corner n at its bits), at
//                                               least those in the bit mask `corners`
//   IndexVertex edgeVertex(x, y, z, axis)       the vertex on the crossed edge from (x, y, z) along
//                                               axis, from value() at its two ends
//   Vec3 centreOutward(Vec3 p)                  a loop centre's outward direction, or zero for
//                                               the loop's mean normal
// classifyPlanes must agree with value() > iso wherever a cell with corners on both sides reads it.
// Planes per classification task, at most (tbb::blocked_range's grain size).
constexpr int64_t kClassifyChunk = 16;

template <class Source>
class EdgeExtractor {
 public:
  EdgeExtractor(const Source& source, double iso, const WorldMap& map)
      : source_(source),
        iso_(iso),
        nx_(source.dims()[0]),
        ny_(source.dims()[1]),
        nz_(source.dims()[2]),
        words_((nx_ + kWordBits - 1) / kWordBits),
        rows_(ny_ * nz_),
        map_(map),
        table_(caseTable()) {
    // Valid x edges (and cells) of each word: x <= nx - 2.
    lastEdgeWord_ = (nx_ - 2) / kWordBits;
    lastEdgeMask_ = ~Word(0) >> (kWordBits - 1 - (nx_ - 2) % kWordBits);
  }

  TriangleMesh run() {
    inside_ = UninitializedArray<Word>(std::size_t(rows_ * words_), "marching cubes: inside bits");
    counts_ = UninitializedArray<RowCounts>(std::size_t(rows_), "marching cubes: row counts");
    // Chunks of at least kClassifyChunk / 2 planes: a source may stream through its chunk's
    // planes (the spline's sums run over two more planes than the chunk).
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz_, kClassifyChunk),
                      [&](const tbb::blocked_range<int64_t>& r) {
                        source_.classifyPlanes(r.begin(), r.end(), bits(0, r.begin()));
                      });
    decisions_.assign(std::size_t(nz_), {});
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz_), [&](const tbb::blocked_range<int64_t>& r) {
      for (int64_t z = r.begin(); z < r.end(); ++z)
        for (int64_t y = 0; y < ny_; ++y) counts_[std::size_t(y + ny_ * z)] = countRow(y, z);
    });
    // Prefix sums, in row order: vertex and triangle ids, and so the mesh, follow the rows.
    firstVertex_ = UninitializedArray<uint64_t>(std::size_t(rows_), "marching cubes: row offsets");
    firstTriangle_ =
        UninitializedArray<uint64_t>(std::size_t(rows_), "marching cubes: row offsets");
    uint64_t vertices = 0, triangles = 0;
    for (int64_t r = 0; r < rows_; ++r) {
      firstVertex_[std::size_t(r)] = vertices;
      firstTriangle_[std::size_t(r)] = triangles;
      vertices += counts_[std::size_t(r)].vertices();
      triangles += counts_[std::size_t(r)].triangles;
    }
    if (vertices > uint64_t(UINT32_MAX))
      throw Error("marching cubes", "the mesh has " + std::to_string(vertices) + " vertices, more than 32-bit ids hold");
    // std::vector zero-fills what it allocates, and in a fresh process the pages are new: on the
    // head CT (2 MB of output) this was a fifth of the extraction, on one thread. The three
    // arrays at once share it between the threads (the triangles are about half the bytes).
    TriangleMesh mesh;
    tbb::parallel_invoke([&] { mesh.triangles.resize(triangles); },
                         [&] { mesh.vertices.resize(vertices); },
                         [&] { mesh.normals.resize(vertices); });
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz_), [&](const tbb::blocked_range<int64_t>& r) {
      RowScratch scratch(words_);
      for (int64_t z = r.begin(); z < r.end(); ++z)
        for (int64_t y = 0; y < ny_; ++y) generateRow(y, z, scratch, mesh);
    });
    return mesh;
  }

 private:
  // The 8 edge masks a row of cells reads, with the running popcount before each word (the rank
  // of an edge among the crossed edges of its family in its row).
  enum Mask { X00, X10, X01, X11, Y00, Y01, Z00, Z10, kMasks };  // family, then (dy, dz)
  struct RowScratch {
    explicit RowScratch(int64_t words) : words(words), masks(std::size_t(kMasks * words)), ranks(masks.size()) {}
    int64_t words;
    std::vector<Word> masks;
    std::vector<uint32_t> ranks;
    Word* mask(int m) { return masks.data() + m * words; }
    uint32_t rank(int m, int64_t x) const {
      const std::size_t at = std::size_t(m * words + x / kWordBits);
      return ranks[at] + uint32_t(popcount(masks[at] & below(int(x % kWordBits))));
    }
  };

  Word* bits(int64_t y, int64_t z) { return inside_.data() + (y + ny_ * z) * words_; }
  const Word* bits(int64_t y, int64_t z) const { return inside_.data() + (y + ny_ * z) * words_; }
  std::size_t rowIndex(int64_t y, int64_t z) const { return std::size_t(y + ny_ * z); }

  // Word w of the crossed x edges of a row: bit x set when samples x and x + 1 differ.
  Word xCrossings(const Word* row, int64_t w) const {
    if (w > lastEdgeWord_) return 0;
    const Word next = w + 1 < words_ ? row[w + 1] : 0;
    const Word crossed = row[w] ^ (row[w] >> 1 | next << (kWordBits - 1));
    return w == lastEdgeWord_ ? crossed & lastEdgeMask_ : crossed;
  }
  // Word w of the cells of the row of cells whose corner rows are a (y, z), b (y+1, z), c (y,
  // z+1), d (y+1, z+1) with corners on both sides: a cell is active when a corner differs from
  // its corner 0, i.e. when its lower x edge in row a is crossed, or a row differs from row a at
  // x or at x + 1 (where row a equals its value at x, or the x edge is crossed).
  Word activeCells(const Word* a, const Word* b, const Word* c, const Word* d, int64_t w) const {
    if (w > lastEdgeWord_) return 0;
    auto differ = [&](int64_t i) { return i < words_ ? (a[i] ^ b[i]) | (a[i] ^ c[i]) | (a[i] ^ d[i]) : Word(0); };
    const Word here = differ(w), next = differ(w + 1);
    const Word active = xCrossings(a, w) | here | (here >> 1 | next << (kWordBits - 1));
    return w == lastEdgeWord_ ? active & lastEdgeMask_ : active;
  }

  static unsigned cellCase(const Word* a, const Word* b, const Word* c, const Word* d, int64_t x) {
    auto pair = [x](const Word* row) {
      const unsigned lo = unsigned(row[x / kWordBits] >> (x % kWordBits) & 1);
      const int64_t x1 = x + 1;
      return lo | unsigned(row[x1 / kWordBits] >> (x1 % kWordBits) & 1) << 1;
    };
    return pair(a) | pair(b) << 2 | pair(c) << 4 | pair(d) << 6;
  }

  // The face decisions of an active cell with ambiguous faces, from the values at their corners
  // only (the spline evaluates each corner it gives).
  unsigned decide(unsigned cubeCase, int64_t x, int64_t y, int64_t z) const {
    double v[8] = {};
    source_.cornerValues(x, y, z, table_.ambiguousCorners[cubeCase], v);
    return faceDecisions(table_, cubeCase, v, iso_);
  }

  // Calls visit(x, entry) for each active cell of the row of cells with corner rows a .. d (see
  // activeCells), in x order: the walk the counting and the generating pass share. A cell with
  // ambiguous faces takes its decisions from decisionsOf(cubeCase, x).
  template <class Decisions, class Visit>
  void forEachActiveCell(const Word* a, const Word* b, const Word* c, const Word* d,
                         Decisions&& decisionsOf, Visit&& visit) const {
    for (int64_t w = 0; w <= lastEdgeWord_; ++w)
      for (Word active = activeCells(a, b, c, d, w); active; active &= active - 1) {
        const int64_t x = w * kWordBits + __builtin_ctzll(active);
        const unsigned cubeCase = cellCase(a, b, c, d, x);
        visit(x, table_.entry(cubeCase,
                              table_.ambiguousFaces[cubeCase] ? decisionsOf(cubeCase, x) : 0));
      }
  }

  RowCounts countRow(int64_t y, int64_t z) {
    RowCounts counts{};
    const Word* a = bits(y, z);
    const bool upY = y + 1 < ny_, upZ = z + 1 < nz_;
    const Word* b = upY ? bits(y + 1, z) : nullptr;
    const Word* c = upZ ? bits(y, z + 1) : nullptr;
    for (int64_t w = 0; w < words_; ++w) {
      counts.xEdges += uint32_t(popcount(xCrossings(a, w)));
      if (upY) counts.yEdges += uint32_t(popcount(a[w] ^ b[w]));
      if (upZ) counts.zEdges += uint32_t(popcount(a[w] ^ c[w]));
    }
    // The decisions are kept, in the plane's cell order, for the generating pass: on the spline
    // each corner is an evaluation, and they were a tenth of its extraction on the abdomen CT.
    std::vector<uint8_t>& decisions = decisions_[std::size_t(z)];
    counts.firstDecision = uint32_t(decisions.size());
    if (!upY || !upZ) return counts;
    const Word* d = bits(y + 1, z + 1);
    forEachActiveCell(
        a, b, c, d,
        [&](unsigned cubeCase, int64_t x) {
          const unsigned made = decide(cubeCase, x, y, z);
          decisions.push_back(uint8_t(made));
          return made;
        },
        [&](int64_t, const CaseEntry& entry) {
          counts.triangles += entry.triangleCount;
          counts.centres += entry.centreCount;
        });
    return counts;
  }

  // Not inlined: inlined into loopCentre's sum, GCC 12.2's SLP vectorizer at -O3 kept the
  // member normals unrounded (not what the float stored in the mesh holds), so centre normals
  // came out an ulp off the slab sweep's; -fno-tree-slp-vectorize hid it too.
  [[gnu::noinline]] WorldVertex edgeVertex(int64_t x, int64_t y, int64_t z, int axis) const {
    const IndexVertex made = source_.edgeVertex(x, y, z, axis);
    return toWorld(map_, made.position, made.outward);
  }

  void generateRow(int64_t y, int64_t z, RowScratch& scratch, TriangleMesh& mesh) const {
    const std::size_t row = rowIndex(y, z);
    const RowCounts& counts = counts_[row];
    if (counts.vertices() == 0 && counts.triangles == 0) return;
    const Word* a = bits(y, z);
    const bool upY = y + 1 < ny_, upZ = z + 1 < nz_;
    const Word* b = upY ? bits(y + 1, z) : nullptr;
    const Word* c = upZ ? bits(y, z + 1) : nullptr;

    // This row's edge vertices, family by family, in x order.
    uint64_t id = firstVertex_[row];
    auto emit = [&](int axis, auto&& crossings) {
      for (int64_t w = 0; w < words_; ++w)
        for (Word m = crossings(w); m; m &= m - 1) {
          const WorldVertex v = edgeVertex(w * kWordBits + __builtin_ctzll(m), y, z, axis);
          mesh.vertices[id] = v.position;
          mesh.normals[id] = v.normal;
          ++id;
        }
    };
    emit(0, [&](int64_t w) { return xCrossings(a, w); });
    if (upY) emit(1, [&](int64_t w) { return a[w] ^ b[w]; });
    if (upZ) emit(2, [&](int64_t w) { return a[w] ^ c[w]; });
    if (counts.triangles == 0) return;

    // The row of cells (y, z): ranks of the crossed edges of the 4 rows around it.
    const Word* d = bits(y + 1, z + 1);
    const Word* corners[4] = {a, b, c, d};
    for (int m = X00; m <= X11; ++m)
      for (int64_t w = 0; w < words_; ++w) scratch.mask(m)[w] = xCrossings(corners[m - X00], w);
    for (int64_t w = 0; w < words_; ++w) {
      scratch.mask(Y00)[w] = a[w] ^ b[w];
      scratch.mask(Y01)[w] = c[w] ^ d[w];
      scratch.mask(Z00)[w] = a[w] ^ c[w];
      scratch.mask(Z10)[w] = b[w] ^ d[w];
    }
    for (int m = 0; m < kMasks; ++m) {
      uint32_t sum = 0;
      for (int64_t w = 0; w < words_; ++w) {
        scratch.ranks[std::size_t(m * words_ + w)] = sum;
        sum += uint32_t(popcount(scratch.mask(m)[w]));
      }
    }
    // First vertex of each family in the rows (y + dy, z + dz), indexed by dy + 2 dz.
    std::size_t neighbour[4] = {row, rowIndex(y + 1, z), rowIndex(y, z + 1), rowIndex(y + 1, z + 1)};
    uint64_t xFirst[4], yFirst[4], zFirst[4];
    for (int n = 0; n < 4; ++n) {
      const RowCounts& rc = counts_[neighbour[n]];
      xFirst[n] = firstVertex_[neighbour[n]];
      yFirst[n] = xFirst[n] + rc.xEdges;
      zFirst[n] = yFirst[n] + rc.yEdges;
    }
    uint64_t centreId = zFirst[0] + counts.zEdges;
    uint64_t triangle = firstTriangle_[row];
    const uint8_t* decision = decisions_[std::size_t(z)].data() + counts.firstDecision;
    auto storedDecisions = [&](unsigned, int64_t) { return unsigned(*decision++); };
    forEachActiveCell(a, b, c, d, storedDecisions, [&](int64_t x, const CaseEntry& entry) {
      // Edge e's vertex id (edgeOffset: the lower end's offsets from the cell's corner 0).
      auto vertexOf = [&](int e) -> uint32_t {
        const auto o = edgeOffset(e);
        const int axis = e / 4;
        if (axis == 0) return uint32_t(xFirst[o[1] + 2 * o[2]] + scratch.rank(X00 + o[1] + 2 * o[2], x));
        if (axis == 1) return uint32_t(yFirst[2 * o[2]] + scratch.rank(Y00 + o[2], x + o[0]));
        return uint32_t(zFirst[o[1]] + scratch.rank(Z00 + o[1], x + o[0]));
      };
      uint32_t centres[4];
      for (int k = 0; k < entry.centreCount; ++k) {
        const WorldVertex centre = loopCentre(
            map_, entry.centreLoops[k],
            [&](int e) {
              const auto o = edgeOffset(e);
              return edgeVertex(x + o[0], y + o[1], z + o[2], e / 4);
            },
            [&](const Vec3& p) { return source_.centreOutward(p); });
        mesh.vertices[centreId] = centre.position;
        mesh.normals[centreId] = centre.normal;
        centres[k] = uint32_t(centreId++);
      }
      for (int t = 0; t < entry.triangleCount; ++t) {
        const uint8_t* e = &entry.edges[3 * t];
        uint32_t ids[3];
        for (int k = 0; k < 3; ++k) ids[k] = e[k] < 12 ? vertexOf(e[k]) : centres[e[k] - 12];
        if (map_.mirrored) std::swap(ids[1], ids[2]);
        mesh.triangles[triangle++] = {ids[0], ids[1], ids[2]};
      }
    });
    // The row used its decisions and no more: up to the next row's first (or the plane's end).
    const std::vector<uint8_t>& planeDecisions = decisions_[std::size_t(z)];
    ISOSPLINE_DCHECK(decision == planeDecisions.data() + (y + 1 < ny_
                                                              ? counts_[row + 1].firstDecision
                                                              : uint32_t(planeDecisions.size())));
    ISOSPLINE_DCHECK(triangle == firstTriangle_[row] + counts.triangles);
    ISOSPLINE_DCHECK(centreId == firstVertex_[row] + counts.vertices());
  }

  const Source& source_;
  double iso_;
  int64_t nx_, ny_, nz_, words_, rows_;
  int64_t lastEdgeWord_ = 0;
  Word lastEdgeMask_ = 0;
  WorldMap map_;
  const CaseTable& table_;
  UninitializedArray<Word> inside_;
  UninitializedArray<RowCounts> counts_;
  // Per plane z: the face decisions of the ambiguous cells of its rows of cells, in row, then x
  // order (RowCounts::firstDecision); each plane written by the one task that counts it.
  std::vector<std::vector<uint8_t>> decisions_;
  UninitializedArray<uint64_t> firstVertex_, firstTriangle_;  // written in full by the prefix sums
};

}  // namespace isospline::mc
