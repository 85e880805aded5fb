#pragma once
// Per-thread scratch of the path-space chains (mlt, erpt): the mutators (they keep scratch
// subpaths), a path-sampler workspace and a replay sampler. Chains borrow one for each call of
// the chain driver and give it back; the pool grows to one per concurrent thread. Mutators
// keep no state between steps, so which scratch a chain gets never changes its result.

#include "speculum/mutation/chain.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"

#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace speculum {

struct ChainScratch {
    MutatorSet set;
    BidirPathSampler::Workspace ws;
    IndependentSampler replay{1};
};

class ChainScratchPool {
public:
    ChainScratchPool(const Scene &scene, const BidirPathSampler &ps,
                     std::vector<std::string> names, const MutatorSettings &ms)
        : m_scene(scene), m_ps(ps), m_names(std::move(names)), m_ms(ms) {}

    std::unique_ptr<ChainScratch> acquire() {
        {
            std::lock_guard lock(m_mutex);
            if (!m_free.empty()) {
                auto s = std::move(m_free.back());
                m_free.pop_back();
                return s;
            }
        }
        auto s = std::make_unique<ChainScratch>();
        for (const std::string &n : m_names)
            s->set.mutators.push_back(make_mutator(n, m_scene, m_ms));
        s->ws = m_ps.make_workspace();
        return s;
    }
    void release(std::unique_ptr<ChainScratch> s) {
        std::lock_guard lock(m_mutex);
        m_free.push_back(std::move(s));
    }

    /// Calls f(ChainScratch &) for every scratch returned to the pool (all of them once the
    /// chains have finished), e.g. to merge the mutators' own counters.
    template <typename F> void for_each(F &&f) {
        std::lock_guard lock(m_mutex);
        for (auto &s : m_free) f(*s);
    }

    /// Borrows a scratch for a scope.
    class Lease {
    public:
        explicit Lease(ChainScratchPool &pool) : m_pool(pool), m_s(pool.acquire()) {}
        ~Lease() { m_pool.release(std::move(m_s)); }
        Lease(const Lease &) = delete;
        Lease &operator=(const Lease &) = delete;
        ChainScratch *operator->() { return m_s.get(); }

    private:
        ChainScratchPool &m_pool;
        std::unique_ptr<ChainScratch> m_s;
    };

private:
    const Scene &m_scene;
    const BidirPathSampler &m_ps;
    std::vector<std::string> m_names;
    MutatorSettings m_ms;
    std::mutex m_mutex;
    std::vector<std::unique_ptr<ChainScratch>> m_free;
};

} // namespace speculum
